//! Opening a bag: cut, truncated and garbage files (seeds: the committed fixture bags).
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(bag) = flatflow_bag::Bag::from_bytes(data, Path::new("fuzz.mcap")) {
        // A bag that opens can be walked and decoded without panicking.
        let _ = bag.topics();
        let _ = bag.decode(&flatflow_msgs::topics::CLOCK);
        let _ = bag.decode(&flatflow_msgs::topics::TRUE_STATE);
    }
});
