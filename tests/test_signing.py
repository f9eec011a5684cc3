"""Signing-key files: raw 32 bytes, 64 hex characters, or a MAVProxy passphrase."""

from __future__ import annotations

import hashlib

import pytest

from mavplan.errors import InputError
from mavplan.link.signing import load_signing_key, parse_signing_key

KEY = bytes(range(32))


def test_a_32_byte_file_is_the_raw_key(tmp_path):
    p = tmp_path / "k.bin"
    p.write_bytes(KEY)
    key = load_signing_key(p)
    assert key.secret == KEY and key.origin == "raw"


def test_64_hex_characters_with_a_newline_are_the_key(tmp_path):
    p = tmp_path / "k.hex"
    p.write_text(KEY.hex().upper() + "\n")
    key = load_signing_key(p)
    assert key.secret == KEY and key.origin == "hex"


def test_other_text_is_a_passphrase_hashed_as_mavproxy_does(tmp_path):
    p = tmp_path / "k.txt"
    p.write_text("correct horse battery staple\n")
    key = load_signing_key(p)
    assert key.secret == hashlib.sha256(b"correct horse battery staple").digest()
    assert key.origin == "passphrase"


def test_the_key_never_appears_in_its_repr():
    key = parse_signing_key(KEY.hex().encode())
    assert KEY.hex() not in repr(key) and KEY.hex() not in str(key)
    assert "32 bytes" in repr(key)


def test_an_empty_or_missing_file_is_refused_by_name(tmp_path):
    empty = tmp_path / "empty.key"
    empty.write_text("  \n")
    with pytest.raises(InputError, match="empty.key.*empty"):
        load_signing_key(empty)
    with pytest.raises(InputError, match="nope.key: cannot read"):
        load_signing_key(tmp_path / "nope.key")


def test_binary_data_of_the_wrong_length_is_refused_without_quoting_it():
    with pytest.raises(InputError, match="33 bytes of binary data") as exc:
        parse_signing_key(b"\xff" * 33, "k.bin")
    assert "\\xff" not in str(exc.value)
