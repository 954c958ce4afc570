"""flatflow services in Python: the CDR codec of ``schemas/*.msg`` (:mod:`.codec`), the
registry of topics and services (:mod:`.registry`), the receivers' plausibility checks
(:mod:`.plausible`), the run file (:mod:`.runconfig`) and the zenoh endpoints, handshake and
report (:mod:`.bus`). The protocol: ARCHITECTURE.md, "Write your own service"."""

from . import registry
from .bus import Bus, Endpoints, Greeter, Publisher, Subscriber, warn
from .codec import CDR_LE_HEADER, Codec, MsgError, fixed_name, name_str, type_name
from .plausible import Checker, Implausible, RunFacts, SeqGuard
from .runconfig import ConfigError, PdGains, RunConfig

__all__ = [
    "Bus",
    "CDR_LE_HEADER",
    "Checker",
    "Codec",
    "ConfigError",
    "Endpoints",
    "Greeter",
    "Implausible",
    "MsgError",
    "PdGains",
    "Publisher",
    "RunConfig",
    "RunFacts",
    "SeqGuard",
    "Subscriber",
    "add_bus_arguments",
    "fixed_name",
    "name_str",
    "open_bus",
    "registry",
    "type_name",
    "warn",
]


def add_bus_arguments(parser) -> None:
    """The bus options of ``flatflow service``: --namespace, --mode, --connect, --listen,
    and --schemas (where the .msg files are)."""
    parser.add_argument("--namespace", default="default", help="key expressions are flatflow/<namespace>/... [default: default]")
    parser.add_argument("--mode", choices=["peer", "client"], default="peer", help="zenoh mode [default: peer]")
    parser.add_argument("--connect", action="append", default=[], metavar="ENDPOINT", help="zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    parser.add_argument("--listen", action="append", default=[], metavar="ENDPOINT", help="zenoh endpoint to listen on (repeatable)")
    parser.add_argument("--schemas", default=None, metavar="DIR", help="the schemas/ directory [default: $FLATFLOW_SCHEMAS, else found above the package or the working directory]")


def open_bus(args, alive_as: str | None = None) -> Bus:
    """The bus the parsed :func:`add_bus_arguments` describe."""
    return Bus(
        Codec(args.schemas),
        args.namespace,
        mode=args.mode,
        connect=args.connect,
        listen=args.listen,
        alive_as=alive_as,
    )
