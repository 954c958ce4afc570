//! CDR decoding of every message type, as a transport's receiver or the logger meets it.
//! Input: a topic name, a newline, the payload (seeds: real messages from a bag).
#![no_main]

use flatflow_msgs::topics::{self, Visit};
use flatflow_msgs::{decode, encode, Message, Topic};
use libfuzzer_sys::fuzz_target;

struct Decode<'a>(&'a [u8]);

impl Visit for Decode<'_> {
    type Out = ();
    fn visit<M: Message>(self, _: Topic<M>) {
        if let Ok(m) = decode::<M>(self.0) {
            // What decodes is finite and re-encodes to a message that decodes the same.
            let again = decode::<M>(&encode(&m));
            assert_eq!(again.ok(), Some(m));
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let Some(cut) = data.iter().position(|&b| b == b'\n') else {
        return;
    };
    let (name, payload) = (&data[..cut], &data[cut + 1..]);
    if let Ok(name) = std::str::from_utf8(name) {
        topics::visit(name, Decode(payload));
        if name == topics::HELLO.name {
            let _ = decode::<flatflow_msgs::Hello>(payload);
        }
    }
});
