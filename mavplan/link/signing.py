"""MAVLink 2 signing keys: read from a file, never printed.

``--signing-key FILE``: the file holds the 32-byte secret key, either as exactly 32 raw
bytes or as 64 hexadecimal characters; anything else is taken as a passphrase and hashed
to the key the way MAVProxy's ``signing`` module does (``passphrase_to_key``: the SHA-256
digest of the passphrase), so ``signing setup PASSPHRASE`` in MAVProxy and this file agree.
The key is applied with pymavlink's ``mavfile.setup_signing(key, sign_outgoing=True)``.
"""

from __future__ import annotations

import hashlib
import string
from dataclasses import dataclass
from pathlib import Path

from mavplan.errors import InputError
from mavplan.inputs import FileProblem, read_regular_file

KEY_BYTES = 32


@dataclass(frozen=True)
class SigningKey:
    """A 32-byte MAVLink 2 signing secret whose repr never shows it.

    Attributes:
        secret: the key bytes (use only to hand to pymavlink).
        origin: how the file held it: ``raw``, ``hex`` or ``passphrase``.
    """

    secret: bytes
    origin: str = "raw"

    def __post_init__(self) -> None:
        if len(self.secret) != KEY_BYTES:
            raise ValueError(f"a signing key is {KEY_BYTES} bytes, not {len(self.secret)}")

    def __repr__(self) -> str:
        return f"SigningKey(<{KEY_BYTES} bytes, from {self.origin}>)"

    __str__ = __repr__


def passphrase_to_key(passphrase: str) -> SigningKey:
    """The key MAVProxy derives from ``passphrase``: SHA-256 of its UTF-8 bytes.

    >>> passphrase_to_key("secret").secret.hex()[:16]
    '2bb80d537b1da3e3'
    """
    return SigningKey(hashlib.sha256(passphrase.encode("utf-8")).digest(), "passphrase")


def parse_signing_key(data: bytes, source: str = "<signing key>") -> SigningKey:
    """The key a signing-key file's bytes hold (raw 32 bytes, 64 hex chars, or a passphrase).

    Args:
        data: the file's content.
        source: the file name, for error messages.

    Raises:
        InputError: the file is empty (or only whitespace). The message never quotes it.
    """
    if len(data) == KEY_BYTES:
        # Exactly 32 bytes is the raw key. (A 32-character passphrase saved with a trailing
        # newline, as `echo` writes it, is 33 bytes and is read as a passphrase.)
        return SigningKey(bytes(data), "raw")
    try:
        text = data.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise InputError(
            source,
            "",
            f"a signing-key file holds 32 raw bytes, 64 hex characters or a UTF-8 passphrase; "
            f"this one has {len(data)} bytes of binary data",
        ) from None
    if not text:
        raise InputError(source, "", "the signing-key file is empty")
    if len(text) == 2 * KEY_BYTES and all(c in string.hexdigits for c in text):
        return SigningKey(bytes.fromhex(text), "hex")
    return passphrase_to_key(text)


def load_signing_key(path: str | Path) -> SigningKey:
    """Read ``path`` and return its key (see :func:`parse_signing_key`).

    Raises:
        InputError: the file cannot be read, or holds no key.
    """
    try:
        # A key file is 32 bytes or a passphrase: 64 KiB is far more than either needs.
        data = read_regular_file(path, max_bytes=65536, what="a signing-key file")
    except FileProblem as exc:
        words = f"cannot read the signing-key file: {exc.os_reason}" if exc.os_reason else exc.problem
        raise InputError(str(path), "", words) from None
    return parse_signing_key(data, str(path))


__all__ = ["KEY_BYTES", "SigningKey", "load_signing_key", "parse_signing_key", "passphrase_to_key"]
