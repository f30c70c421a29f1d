"""Exceptions raised by msgs_json."""

__all__ = ['KeyFileError', 'MessageError', 'TrustError']


class MessageError(ValueError):
    """A document that cannot be decoded or encoded; the message says what is wrong."""


class TrustError(MessageError):
    """A document refused for its origin: unsigned, unknown or not-allowed key, altered,
    replayed, or out of the time window."""


class KeyFileError(ValueError):
    """A key file or keyring that cannot be used (permissions, format)."""
