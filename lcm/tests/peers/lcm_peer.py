"""Real-LCM peer for wtw-hal-go1's interop tests (PyPI lcm 1.5.3).

  lcm_peer.py pub URL            stdin: JSON [[channel, hex], ...]; publishes each, 2 ms apart
  lcm_peer.py sub URL COUNT SECS prints READY, then one "channel hex" line per message received
"""
import json
import sys
import time

import lcm


def main():
    mode, url = sys.argv[1], sys.argv[2]
    lc = lcm.LCM(url)
    if mode == "pub":
        for channel, hexdata in json.load(sys.stdin):
            lc.publish(channel, bytes.fromhex(hexdata))
            time.sleep(0.002)
        return
    count, seconds = int(sys.argv[3]), float(sys.argv[4])
    got = []
    lc.subscribe(".*", lambda ch, data: got.append((ch, data)))
    print("READY", flush=True)
    deadline = time.time() + seconds
    while len(got) < count and time.time() < deadline:
        lc.handle_timeout(50)
    for ch, data in got:
        print(ch, data.hex(), flush=True)


if __name__ == "__main__":
    main()
