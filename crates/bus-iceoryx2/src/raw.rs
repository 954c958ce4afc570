//! The raw subscriber's typed ports, chosen by topic name: `flatflow_msgs::topics::visit`
//! gives the topic's message type, whose shared-memory layout `Message` already promises
//! (feature `iceoryx2` of `flatflow-msgs`), so no table of types is kept here.

use crate::ports::receive_port;
use crate::{backend, backend_err, IceoryxBus, Ipc};
use flatflow_bus::BusError;
use flatflow_msgs::topics::{self, Visit};
use flatflow_msgs::{encode, Message, MsgError, Topic};
use iceoryx2::port::subscriber::Subscriber;

/// A typed subscriber whose samples come out as CDR bytes.
pub(crate) trait ReceiveCdr: Send {
    /// The next sample, if any: its CDR encoding, or why it is invalid.
    fn receive_cdr(&self) -> Result<Option<Result<Vec<u8>, MsgError>>, BusError>;
}

impl<T: Message> ReceiveCdr for Subscriber<Ipc, T, ()> {
    fn receive_cdr(&self) -> Result<Option<Result<Vec<u8>, MsgError>>, BusError> {
        let sample = self.receive().map_err(|e| backend_err("receive", e))?;
        Ok(sample.map(|s| check_finite(s.payload()).map(|()| encode(s.payload()))))
    }
}

/// The receiving port of the recorded topic `name`, typed by the topic's message type.
pub(crate) fn raw_port(bus: &IceoryxBus, name: &str) -> Result<Box<dyn ReceiveCdr>, BusError> {
    struct Make<'a>(&'a IceoryxBus);
    impl Visit for Make<'_> {
        type Out = Result<Box<dyn ReceiveCdr>, BusError>;
        fn visit<M: Message>(self, topic: Topic<M>) -> Self::Out {
            Ok(Box::new(receive_port::<M>(self.0, topic.name)?))
        }
    }
    topics::visit(name, Make(bus)).unwrap_or_else(|| Err(backend(format!("unknown topic {name}"))))
}

/// Checks that every float of `msg` is finite (the check `decode` does on the other backends).
pub(crate) fn check_finite<M: Message>(msg: &M) -> Result<(), MsgError> {
    match msg.first_non_finite() {
        Some((index, value)) => Err(MsgError::NonFinite {
            type_name: M::TYPE_NAME,
            index,
            value,
        }),
        None => Ok(()),
    }
}
