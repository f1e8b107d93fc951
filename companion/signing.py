"""MAVLink 2 message signing: the shared 32-byte secret, kept in a file only its owner reads.

Key file: 64 hexadecimal characters (the 32-byte secret), made by ``companion signing keygen
FILE`` with mode 600. A key file readable by group or others is refused. The same key goes to
the companion (``--signing-key``), the SITL (``--signing-key``) or a real autopilot
(``companion signing provision``, which sends SETUP_SIGNING over a link you trust, e.g. USB).
"""

from __future__ import annotations

import os
import secrets
import stat
from pathlib import Path

KEY_BYTES = 32
RADIO_STATUS_ID = 109  # the one message the MAVLink specification accepts unsigned


class SigningKeyError(ValueError):
    """The key file is missing, malformed or readable by others; the message says which."""


def generate_key(path: str | Path) -> Path:
    path = Path(path)
    if path.exists():
        raise SigningKeyError(f"{path}: exists already; not overwriting a key")
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_hex(KEY_BYTES) + "\n")
    return path


def load_key(path: str | Path) -> bytes:
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except OSError as exc:
        raise SigningKeyError(f"{path}: cannot read the signing key: {exc.strerror}") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise SigningKeyError(f"{path}: the signing key is readable by others "
                              f"(mode {stat.S_IMODE(mode):o}); run: chmod 600 {path}")
    text = path.read_text(encoding="ascii", errors="replace").strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise SigningKeyError(f"{path}: expected {2 * KEY_BYTES} hexadecimal characters "
                              "(make one with: companion signing keygen FILE)") from None
    if len(key) != KEY_BYTES:
        raise SigningKeyError(f"{path}: the key has {len(key)} bytes, expected {KEY_BYTES}")
    return key


def accept_only_radio_status(mav, msg_id: int) -> bool:
    """allow_unsigned_callback: what the MAVLink specification allows unsigned."""
    return msg_id == RADIO_STATUS_ID


def accept_unsigned(mav, msg_id: int) -> bool:
    return True
