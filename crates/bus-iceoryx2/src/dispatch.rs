//! From the generic `M: Message` of the bus interface to iceoryx2's `ZeroCopySend` types.
//!
//! The `Bus` trait only promises `M: Message`, while iceoryx2 needs `M: ZeroCopySend`. Every
//! pipeline message type implements both (feature `iceoryx2` of `flatflow-msgs`), so ports are
//! built by looking the type up by its `TYPE_NAME` among the known types, and values cross the
//! boundary as `&dyn Any`, checked by a downcast (a foreign type with a borrowed name is an
//! error, never undefined behaviour).

use crate::{backend, Ipc};
use flatflow_bus::BusError;
use flatflow_msgs::{
    encode, Clock, Command, ControllerDiag, FlatState, Hello, Measurement, Message, MsgError,
    RealtimeDiag, ReferenceWindow, Report, Timing, TrueState,
};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ZeroCopySend;
use std::any::Any;
use std::fmt::Debug;

/// A message type that travels over shared memory.
pub(crate) trait ShmMessage: Message + ZeroCopySend + Debug {}
impl<T: Message + ZeroCopySend + Debug> ShmMessage for T {}

/// Something built for one concrete message type (a publisher, a subscriber).
pub(crate) trait ForType {
    /// What is built.
    type Out;
    /// Builds it for `T`.
    fn build<T: ShmMessage>(self) -> Result<Self::Out, BusError>;
}

/// Builds `what` for the message type called `type_name`.
pub(crate) fn for_type<W: ForType>(type_name: &str, what: W) -> Result<W::Out, BusError> {
    macro_rules! try_each {
        ($($T:ty),*) => {
            $(if type_name == <$T as Message>::TYPE_NAME {
                return what.build::<$T>();
            })*
        };
    }
    try_each!(
        Measurement,
        TrueState,
        Clock,
        FlatState,
        ReferenceWindow,
        Command,
        ControllerDiag,
        Timing,
        Report,
        Hello,
        RealtimeDiag
    );
    Err(backend(format!(
        "message type {type_name} has no shared-memory layout here"
    )))
}

/// The sending half of a typed iceoryx2 publisher.
pub(crate) trait SendPort: Send {
    /// Loans a slot, writes `msg` into it and sends it.
    fn send(&self, msg: &dyn Any) -> Result<(), BusError>;
}

/// The receiving half of a typed iceoryx2 subscriber.
pub(crate) trait ReceivePort: Send {
    /// Copies the next sample, if any, into `out` (an `Option<T>`); false when none waits.
    fn receive_into(&self, out: &mut dyn Any) -> Result<bool, BusError>;
    /// The next sample, if any: its CDR encoding, or why it is invalid.
    fn receive_cdr(&self) -> Result<Option<Result<Vec<u8>, MsgError>>, BusError>;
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

fn wrong_type<T: Message>() -> BusError {
    backend(format!(
        "value passed to a {} port is of another type",
        T::TYPE_NAME
    ))
}

impl<T: ShmMessage> SendPort for Publisher<Ipc, T, ()> {
    fn send(&self, msg: &dyn Any) -> Result<(), BusError> {
        let msg = msg.downcast_ref::<T>().ok_or_else(wrong_type::<T>)?;
        let slot = self
            .loan_uninit()
            .map_err(|e| backend(format!("loan: {e}")))?;
        slot.write_payload(*msg)
            .send()
            .map_err(|e| backend(format!("send: {e}")))?;
        Ok(())
    }
}

impl<T: ShmMessage> ReceivePort for Subscriber<Ipc, T, ()> {
    fn receive_into(&self, out: &mut dyn Any) -> Result<bool, BusError> {
        let out = out
            .downcast_mut::<Option<T>>()
            .ok_or_else(wrong_type::<T>)?;
        match self
            .receive()
            .map_err(|e| backend(format!("receive: {e}")))?
        {
            Some(sample) => {
                *out = Some(*sample.payload());
                Ok(true)
            }
            None => Ok(false),
        }
    }

    fn receive_cdr(&self) -> Result<Option<Result<Vec<u8>, MsgError>>, BusError> {
        let sample = self
            .receive()
            .map_err(|e| backend(format!("receive: {e}")))?;
        Ok(sample.map(|s| check_finite(s.payload()).map(|()| encode(s.payload()))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flatflow_msgs::topics;

    struct Name;
    impl ForType for Name {
        type Out = &'static str;
        fn build<T: ShmMessage>(self) -> Result<&'static str, BusError> {
            Ok(T::TYPE_NAME)
        }
    }

    #[test]
    fn every_pipeline_topic_has_a_shared_memory_type() {
        for t in topics::ALL {
            assert_eq!(for_type(t.type_name, Name).unwrap(), t.type_name);
        }
        assert!(for_type("flatflow_msgs/msg/Nope", Name).is_err());
    }
}
