"""``mtlmilp serve``: the receding-horizon controller live, over a WebSocket, with an interactive page.

:class:`~mtlmilp.serve.session.LiveSession` is one run (controller, world, executed path);
:func:`~mtlmilp.serve.app.make_app` serves it (Starlette; needs the ``serve`` extra);
:mod:`~mtlmilp.serve.protocol` checks every message against ``protocol.schema.json``.
The protocol is written down in ``docs/protocol.md``.
"""

from .protocol import ProtocolError, parse_client_message, schema, validate
from .session import LiveSession

__all__ = ["LiveSession", "ProtocolError", "make_app", "parse_client_message", "schema", "validate"]


def make_app(session, token=None, **options):
    """The ASGI application (imports Starlette only when called); ``options``: see :func:`mtlmilp.serve.app.make_app`."""
    from .app import make_app as _make_app

    return _make_app(session, token, **options)
