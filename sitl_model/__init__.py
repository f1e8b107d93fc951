"""The built-in SITL vehicle: rigid-body physics with ground contact, the PX4-like mixer, the
autopilots' attitude, rate and position loops, and the MAVLink autopilot emulation of PX4 and
ArduCopter (``sitl-vehicle``).

May import: ``companion.control``, ``companion.vehicle``, ``companion.config``,
``companion.records`` and the link layer's protocol pieces (``companion.link``: connection,
signing, autopilot mode encodings); never ``companion.flight``, ``tools``, ``cli`` or
``reference`` (tests/test_layering.py). Promises: it speaks MAVLink as the autopilots do, from
the autopilots' own source where the docs and the code differ.
"""

import companion as _companion  # noqa: E402, F401  (first: COMPANION_INTERPRETED applies here too)
