"""MAVLink 2 signing keys as MAVProxy takes them."""

from __future__ import annotations

import hashlib
import re

from convoy_mav.link.errors import SigningError

_HEX64 = re.compile(r"^[0-9a-fA-F]{64}$")


def parse_signing_key(text: str) -> bytes:
    """`--signing-key` -> the 32-byte secret key.

    64 hex digits are taken as the key itself; anything else is a passphrase hashed with SHA-256,
    as MAVProxy's `signing setup PASSPHRASE` does, so both tools derive the same key.
    """
    if text is None or text == "":
        raise SigningError("--signing-key: empty; expected a passphrase or 64 hex digits")
    if _HEX64.match(text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()
