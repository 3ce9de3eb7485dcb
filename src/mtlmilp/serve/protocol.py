"""The ``/ws`` message protocol: limits, the JSON Schema and the checks of every client message.

Every message is one JSON object with a ``type``.  The shapes are written down once, in
``protocol.schema.json`` next to this module (JSON Schema 2020-12, shipped with the package and
reproduced in ``docs/protocol.md``); :func:`validate` checks a value against it with a small
validator of our own (the keywords the schema uses: ``type``, ``const``, ``enum``,
``properties``, ``required``, ``additionalProperties``, ``items``, ``minItems``/``maxItems``,
``minimum``, ``minLength``/``maxLength``, ``pattern``, ``oneOf``, ``$ref``), so the server needs
no JSON-Schema dependency.  :func:`parse_client_message` then adds what a schema cannot say
(finite numbers, sizes against the scenario are checked by the session).

Limits (why): :data:`MAX_MESSAGE_BYTES` 64 KiB is ~100x the largest sane message (a 64-face
polytope); the transport itself refuses messages above :data:`TRANSPORT_MAX_BYTES` 16 MiB by
closing the socket (code 1009), everything in between gets an ``error`` reply and is dropped
unparsed.  The rate limit is a token bucket per connection (:data:`RATE_PER_S` messages per second,
bursts up to :data:`RATE_BURST`; a message over it earns no refill, :class:`RateLimiter`): a robot
at 10 Hz and a user dragging regions stay far below it, a flood is answered with one ``error`` line
per message and never reaches the controller.
"""

from __future__ import annotations

import json
import math
import re
import time
from functools import lru_cache
from importlib import resources
from typing import Any

from ..errors import MtlMilpError
from ..scenarios.loader import MAX_MAGNITUDE

__all__ = [
    "CLIENT_TYPES", "MAX_MESSAGE_BYTES", "ProtocolError", "RATE_BURST", "RATE_PER_S", "RateLimiter",
    "TRANSPORT_MAX_BYTES", "parse_client_message", "schema", "validate",
]

MAX_MESSAGE_BYTES = 64 * 1024
TRANSPORT_MAX_BYTES = 16 * 1024 * 1024
RATE_PER_S = 50.0
RATE_BURST = 100
CLIENT_TYPES = ("state", "region", "remove", "reset", "pause")
SERVER_TYPES = ("world", "input", "ack", "error")

#: An error reply is one line of at most this many characters.
MAX_ERROR_CHARS = 300


class ProtocolError(MtlMilpError, ValueError):
    """A client message that the server refuses; the text is the one-line ``error`` reply."""


@lru_cache(maxsize=1)
def schema() -> dict:
    """The protocol's JSON Schema (``protocol.schema.json``)."""
    text = resources.files("mtlmilp.serve").joinpath("protocol.schema.json").read_text(encoding="utf-8")
    return json.loads(text)


def one_line(message: str) -> str:
    """Collapse whitespace and cut to :data:`MAX_ERROR_CHARS` (an error reply is one line)."""
    text = " ".join(str(message).split()) or "error"
    return text if len(text) <= MAX_ERROR_CHARS else text[: MAX_ERROR_CHARS - 3] + "..."


# --- a small JSON Schema validator ------------------------------------------------------------

_JSON_TYPES = {
    "object": lambda v: isinstance(v, dict),
    "array": lambda v: isinstance(v, list),
    "string": lambda v: isinstance(v, str),
    "boolean": lambda v: isinstance(v, bool),
    "null": lambda v: v is None,
    "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
}


def _type_name(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, (int, float, _Unfit)):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "an array"
    return "an object"


def _resolve(node: dict, root: dict) -> dict:
    while "$ref" in node:
        ref = node["$ref"]
        if not ref.startswith("#/"):
            raise ValueError(f"only local $ref are supported, got {ref}")
        target = root
        for part in ref[2:].split("/"):
            target = target[part]
        node = target
    return node


def validate(value: Any, node: dict | None = None, path: str = "", root: dict | None = None) -> None:
    """Raise :class:`ProtocolError` naming the first place where ``value`` does not fit the schema."""
    root = schema() if root is None else root
    node = _resolve(root if node is None else node, root)
    where = path or "message"
    if isinstance(value, _Unfit):
        raise ProtocolError(f"{where}: {value.problem}")
    if "oneOf" in node:
        # the protocol's alternatives are told apart by their `type` constant: report that branch's error
        branches = [_resolve(b, root) for b in node["oneOf"]]
        if isinstance(value, dict) and all("type" in b.get("properties", {}) for b in branches):
            kinds: Any = {b["properties"]["type"].get("const"): b for b in branches}  # (a list below, for "type")
            if value.get("type") not in kinds:
                known = ", ".join(k for k in kinds if k)
                raise ProtocolError(f"{where}.type: is {_short(value.get('type'))}, expected one of {known}")
            validate(value, kinds[value["type"]], path, root)
            return
        errors = []
        for b in branches:
            try:
                validate(value, b, path, root)
            except ProtocolError as exc:
                errors.append(str(exc))
        if len(errors) != len(branches) - 1:
            raise ProtocolError(errors[0] if errors else f"{where}: matches more than one alternative")
        return
    if "type" in node:
        kinds = node["type"] if isinstance(node["type"], list) else [node["type"]]
        if not any(_JSON_TYPES[k](value) for k in kinds):
            raise ProtocolError(f"{where}: must be {' or '.join(kinds)}, got {_type_name(value)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ProtocolError(f"{where}: must be a finite number, got {value}")
    if isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) > MAX_MAGNITUDE:
        raise ProtocolError(f"{where}: {float(value):.3g} is too large (at most {MAX_MAGNITUDE:g} in magnitude)")
    if "const" in node and value != node["const"]:
        raise ProtocolError(f"{where}: must be {node['const']!r}, got {_short(value)}")
    if "enum" in node and value not in node["enum"]:
        raise ProtocolError(f"{where}: is {_short(value)}, expected one of {', '.join(map(str, node['enum']))}")
    if isinstance(value, (int, float)) and not isinstance(value, bool) and "minimum" in node:
        if value < node["minimum"]:
            raise ProtocolError(f"{where}: must be at least {node['minimum']}, got {value:g}")
    if isinstance(value, str):
        if len(value) < node.get("minLength", 0):
            raise ProtocolError(f"{where}: must not be empty")
        if "maxLength" in node and len(value) > node["maxLength"]:
            raise ProtocolError(f"{where}: is {len(value)} characters long, at most {node['maxLength']}")
        if "pattern" in node and not re.search(node["pattern"], value):
            raise ProtocolError(f"{where}: {_short(value)} is not a valid name (letters, digits, _; not a digit first)")
    if isinstance(value, list):
        if len(value) < node.get("minItems", 0):
            raise ProtocolError(f"{where}: has {len(value)} entries, needs at least {node['minItems']}")
        if "maxItems" in node and len(value) > node["maxItems"]:
            raise ProtocolError(f"{where}: has {len(value)} entries, at most {node['maxItems']}")
        if "items" in node:
            for i, item in enumerate(value):
                validate(item, node["items"], f"{where}[{i}]", root)
    if isinstance(value, dict):
        props = node.get("properties", {})
        for key in node.get("required", ()):
            if key not in value:
                raise ProtocolError(f"{where}: `{key}` is missing")
        extra = node.get("additionalProperties", True)
        for key, item in value.items():
            if key in props:
                validate(item, props[key], f"{where}.{key}" if path else key, root)
            elif extra is False:
                raise ProtocolError(f"{where}: unknown key `{_cut(key)}` (allowed: {', '.join(props)})")
            elif isinstance(extra, dict):
                validate(item, extra, f"{where}.{key}", root)


def _cut(text: str, n: int = 40) -> str:
    return text if len(text) <= n else text[:n] + "..."


def _short(value) -> str:
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return _cut(text)


# --- client messages ---------------------------------------------------------------------------

class _Unfit:
    """A JSON number the protocol cannot take (``NaN``, ``Infinity``, an overflow, an integer of many digits).

    The decoder keeps it as this marker instead of failing, so that :func:`validate` can name the field
    it stands in (``x[0]: ...``) and no number outside the floats ever reaches the session.
    """

    __slots__ = ("problem",)

    def __init__(self, problem: str) -> None:
        self.problem = problem


#: An integer literal of more digits than this is refused unread (1e12, the largest magnitude, has 13).
MAX_INTEGER_DIGITS = 15


def _constant(token: str) -> _Unfit:
    return _Unfit(f"{token} is not a number in JSON (numbers must be finite)")


def _float(text: str) -> float | _Unfit:
    value = float(text)
    if not math.isfinite(value):
        return _Unfit(f"{_cut(text, 20)} overflows to infinity (numbers must be finite)")
    return value


def _int(text: str) -> int | _Unfit:
    digits = len(text.lstrip("-"))
    if digits > MAX_INTEGER_DIGITS:  # not converted: a float() of it would overflow, an int() may be slow
        return _Unfit(f"a {digits}-digit integer is too large (at most {MAX_MAGNITUDE:g} in magnitude)")
    return int(text)


def parse_client_message(data: str | bytes) -> dict:
    """Decode and check one client message; raise :class:`ProtocolError` with the reply's text.

    Checks, in order: the size cap, UTF-8, JSON, an object with a client ``type``, then the schema.
    ``NaN``/``Infinity``, numbers that overflow to infinity and integers of more than
    :data:`MAX_INTEGER_DIGITS` digits are decoded as markers that the schema check refuses with the
    field's name (``x[0]: a 400-digit integer is too large ...``).
    """
    size = len(data)
    if size > MAX_MESSAGE_BYTES:
        raise ProtocolError(f"message too large: {size} bytes, at most {MAX_MESSAGE_BYTES}")
    if isinstance(data, bytes):
        try:
            data = data.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ProtocolError(f"not UTF-8 text (byte {exc.start})") from None
    if not data.strip():
        raise ProtocolError("empty message: send a JSON object with a `type`")
    try:
        value = json.loads(data, parse_constant=_constant, parse_float=_float, parse_int=_int)
    except (ValueError, RecursionError) as exc:
        raise ProtocolError(f"not valid JSON: {getattr(exc, 'msg', exc)} "
                            f"(line {getattr(exc, 'lineno', '?')}, column {getattr(exc, 'colno', '?')})") from None
    if not isinstance(value, dict):
        raise ProtocolError(f"a message must be a JSON object with a `type`, got {_type_name(value)}")
    kind = value.get("type")
    if isinstance(kind, _Unfit):
        raise ProtocolError(f"type: {kind.problem}")
    if kind not in CLIENT_TYPES:
        if kind in SERVER_TYPES:
            raise ProtocolError(f"`type` {kind!r} is a server message; a client sends {', '.join(CLIENT_TYPES)}")
        raise ProtocolError(f"type: is {_short(kind)}, expected one of {', '.join(CLIENT_TYPES)}")
    validate(value)
    return value


class RateLimiter:
    """Token bucket: ``burst`` messages at once, refilled at ``rate`` per second.

    A client that sends faster than ``rate`` gets ``rate`` messages a second through and the rest
    refused (a robot at 60 Hz against a limit of 50/s loses a sixth of its messages, not all of them).
    The bucket is asked as each message arrives (the connection's reader, not its worker), so a flood
    queued behind a slow step is judged by its arrival, not let through later.
    """

    def __init__(self, rate: float = RATE_PER_S, burst: int = RATE_BURST, clock=time.monotonic) -> None:
        self.rate, self.burst, self.clock = float(rate), float(burst), clock
        self.tokens = float(burst)
        self.last = clock()

    def allow(self) -> bool:
        now = self.clock()
        tokens = min(self.burst, self.tokens + (now - self.last) * self.rate)
        self.last = now
        if tokens >= 1.0:
            self.tokens = tokens - 1.0
            return True
        self.tokens = tokens  # the refill is kept: the next message may pass
        return False

    def refusal(self) -> str:
        """The ``error`` reply to a message over the limit."""
        return f"rate limit: more than {self.rate:g} messages/s (bursts of {self.burst:g}); message dropped"
