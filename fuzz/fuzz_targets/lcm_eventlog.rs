//! The LCM event-log reader on arbitrary bytes: events or an error, never a panic, and never more
//! bytes held than the input has (forged lengths must not allocate).
#![no_main]
use libfuzzer_sys::fuzz_target;
use wtw_lcm::eventlog::{LogEvent, LogReader};

fuzz_target!(|data: &[u8]| {
    let mut reader = LogReader::new(data);
    let mut event = LogEvent::default();
    let mut total = 0usize;
    while let Ok(true) = reader.read_into(&mut event) {
        total += event.channel.len() + event.data.len();
        assert!(total <= data.len());
    }
});
