//! The core WTW controller as the runner's [`ControlLaw`].

use crate::runner::{ControlLaw, LawFault};
use wtw_core::controller::{Controller, Fault};
use wtw_core::policy::Policy;
use wtw_core::types::{Command, JointTargets, SensorFrame};

impl<P: Policy, const F: usize> ControlLaw for Controller<P, F> {
    fn reset(&mut self) -> JointTargets {
        Controller::reset(self)
    }
    fn step(&mut self, sensors: &SensorFrame, command: &Command) -> JointTargets {
        Controller::step(self, sensors, command)
    }
    fn warm(&self) {
        Controller::warm(self)
    }
    fn fault(&self) -> Option<LawFault> {
        Controller::fault(self).map(|f| match f {
            Fault::Tilt => LawFault::Tilt,
            Fault::NonFiniteSensors | Fault::NonFiniteCommand => LawFault::NonFiniteInput,
            Fault::NonFiniteOutput => LawFault::NonFiniteOutput,
            Fault::StaleSensors => LawFault::StaleSensors,
            #[allow(unreachable_patterns)]
            _ => LawFault::Other,
        })
    }
}
