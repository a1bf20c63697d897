#!/usr/bin/env python3
"""Derives go1_isaac.xml (the model wtw-sim runs) from the Menagerie MJCF and the WTW URDF.

Run from this folder: python3 derive_go1_isaac.py  (standard library only; the output is committed).

What it changes, and why (an Isaac-Gym-like model of the robot the WTW policy was trained on):
- inertials (mass, COM, full inertia) of trunk, hips, thighs and calves from the WTW URDF, with the
  fixed foot (0.06 kg) and IMU link merged into their parents as Isaac Gym collapses fixed joints;
- joint ranges from the WTW URDF; joint damping, armature and frictionloss 0 (the URDF has none);
- every geom condim 3, friction 1 (Isaac Gym defaults); feet radius 0.02 with a stiff solimp
  (0.9 0.95 0.001) so they sink ~0.4 mm instead of Menagerie's deliberately soft ~18 mm;
- position actuators replaced by unlimited gear-1 motors: wtw-sim computes the PD torque (or the
  actuator network's) itself every physics step and clips it at 33.5 N·m (URDF effort);
- timestep 0.005 (Isaac Gym sim dt); Menagerie's elliptic cone with impratio 100 kept, so feet do
  not creep under the soft-constraint friction (Isaac Gym's PhysX friction does not creep either);
- IMU sensors (framequat, gyro, accelerometer at site imu) and touch sensors at the four foot sites;
- the home keyframe removed (wtw-sim starts from the WTW default pose at 0.34 m);
- a <!-- TERRAIN --> marker in the worldbody, where wtw-sim inserts the floor and platforms.
"""
import re
import xml.etree.ElementTree as ET

LEGS = ["FR", "FL", "RR", "RL"]


def vec(s):
    return [float(x) for x in s.split()]


def urdf_inertials(path):
    root = ET.parse(path).getroot()
    out = {}
    for link in root.findall("link"):
        i = link.find("inertial")
        if i is None:
            continue
        o = i.find("origin")
        pos = vec(o.get("xyz")) if o is not None else [0.0, 0.0, 0.0]
        m = float(i.find("mass").get("value"))
        a = i.find("inertia").attrib
        inertia = [[float(a["ixx"]), float(a["ixy"]), float(a["ixz"])],
                   [float(a["ixy"]), float(a["iyy"]), float(a["iyz"])],
                   [float(a["ixz"]), float(a["iyz"]), float(a["izz"])]]
        out[link.get("name")] = (m, pos, inertia)
    return out


def merge(parts):
    """Combines (mass, com, inertia about com) bodies given in one frame (parallel-axis theorem)."""
    mass = sum(p[0] for p in parts)
    com = [sum(p[0] * p[1][k] for p in parts) / mass for k in range(3)]
    total = [[0.0] * 3 for _ in range(3)]
    for m, c, inertia in parts:
        d = [c[k] - com[k] for k in range(3)]
        d2 = sum(x * x for x in d)
        for r in range(3):
            for s in range(3):
                total[r][s] += inertia[r][s] + m * ((d2 if r == s else 0.0) - d[r] * d[s])
    return mass, com, total


def inertial_xml(mass, com, inertia):
    full = [inertia[0][0], inertia[1][1], inertia[2][2], inertia[0][1], inertia[0][2], inertia[1][2]]
    return ('<inertial pos="%s" mass="%.6g" fullinertia="%s"/>'
            % (" ".join("%.6g" % x for x in com), mass, " ".join("%.9g" % x for x in full)))


def main():
    urdf = urdf_inertials("go1_wtw.urdf")
    text = open("go1_menagerie_nomesh.xml").read()

    def replace_inertial(body, new):
        nonlocal text
        pattern = re.compile(r'(<body name="%s"[^>]*>(?:\s*<site[^>]*/>)*\s*)<inertial[^>]*/>' % body, re.S)
        text, n = pattern.subn(lambda m: m.group(1) + new, text)
        assert n == 1, body

    trunk = merge([urdf["trunk"], urdf["imu_link"]])
    replace_inertial("trunk", inertial_xml(*trunk))
    for leg in LEGS:
        replace_inertial(leg + "_hip", inertial_xml(*urdf[leg + "_hip"]))
        replace_inertial(leg + "_thigh", inertial_xml(*urdf[leg + "_thigh"]))
        foot_m, _, foot_i = urdf[leg + "_foot"]
        calf = merge([urdf[leg + "_calf"], (foot_m, [0.0, 0.0, -0.213], foot_i)])
        replace_inertial(leg + "_calf", inertial_xml(*calf))

    subs = [
        ('<option cone="elliptic" impratio="100"/>', '<option timestep="0.005" cone="elliptic" impratio="100"/>'),
        ('<geom friction="0.6" margin="0.001" condim="1"/>', '<geom friction="1" margin="0.001" condim="3"/>'),
        ('<joint axis="0 1 0" damping="2" armature="0.01" frictionloss="0.2"/>',
         '<joint axis="0 1 0" damping="0" armature="0" frictionloss="0"/>'),
        ('<position kp="100" forcerange="-23.7 23.7"/>', '<motor gear="1"/>'),
        ('<joint axis="1 0 0" damping="1" range="-0.863 0.863"/>',
         '<joint axis="1 0 0" damping="0" range="-0.802851 0.802851"/>'),
        ('<position ctrlrange="-0.863 0.863"/>', ''),
        ('<joint range="-0.686 4.501"/>', '<joint range="-1.047198 4.18879"/>'),
        ('<position ctrlrange="-0.686 4.501"/>', ''),
        ('<joint range="-2.818 -0.888"/>', '<joint range="-2.696534 -0.916298"/>'),
        ('<position forcerange="-35.55 35.55" ctrlrange="-2.818 -0.888"/>', ''),
        ('<geom type="sphere" size="0.023" pos="0 0 -0.213" priority="1" solimp="0.015 1 0.031" condim="6"\n'
         '            friction="0.8 0.02 0.01"/>',
         '<geom type="sphere" size="0.02" pos="0 0 -0.213" priority="1" solimp="0.9 0.95 0.001" condim="3"\n'
         '            friction="1"/>'),
    ]
    for old, new in subs:
        assert old in text, old
        text = text.replace(old, new)
    text = re.sub(r'<position class="(\w+)" name="(\w+)" joint="(\w+)"/>',
                  r'<motor name="\2" joint="\3"/>', text)
    text = re.sub(r"\s*<keyframe>.*?</keyframe>", "", text, flags=re.S)
    text = text.replace("  <worldbody>\n", "  <worldbody>\n    <!-- TERRAIN -->\n", 1)
    sensors = ['    <framequat name="imu_quat" objtype="site" objname="imu"/>',
               '    <gyro name="imu_gyro" site="imu"/>',
               '    <accelerometer name="imu_accel" site="imu"/>']
    sensors += ['    <touch name="%s_touch" site="%s"/>' % (leg, leg) for leg in LEGS]
    text = text.replace("</actuator>", "</actuator>\n\n  <sensor>\n" + "\n".join(sensors) + "\n  </sensor>")
    text = text.replace(
        "<!-- Mesh-free derivative",
        "<!-- GENERATED by derive_go1_isaac.py from go1_menagerie_nomesh.xml and go1_wtw.urdf: an\n"
        "       Isaac-Gym-like Go1 for wtw-sim (see the script for every change). Do not edit by hand.\n"
        "       Original note: Mesh-free derivative", 1)
    text = text.replace('<mujoco model="go1">', '<mujoco model="go1_isaac">', 1)
    open("go1_isaac.xml", "w").write(text)


if __name__ == "__main__":
    main()
