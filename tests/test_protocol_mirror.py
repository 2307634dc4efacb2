"""The Python mirror of the wire protocol against the server binary's own
account of its #[repr(C)] headers (issue 6): type names, sizes, field
offsets and types, command numbers and the step sections."""

from __future__ import annotations

import ctypes
import json
import sys
from pathlib import Path

from conftest import ROOT, run

sys.path.insert(0, str(ROOT / "python-client"))

from tensiongym import protocol  # noqa: E402

CTYPES = {"u32": ctypes.c_uint32, "u64": ctypes.c_uint64, "u64[10]": ctypes.c_uint64 * 10}


def test_headers_match_the_server(server: Path) -> None:
    proc = run(server, "--describe-protocol")
    assert proc.returncode == 0, proc.stderr
    rust = json.loads(proc.stdout)
    assert rust["protocol_version"] == protocol.PROTOCOL_VERSION
    assert set(rust["headers"]) == set(protocol.HEADERS)
    for name, spec in rust["headers"].items():
        cls = protocol.HEADERS[name]
        assert cls.type_name() == spec["type_name"]
        assert ctypes.sizeof(cls) == spec["size"], name
        fields = dict(cls._fields_)
        assert [f["name"] for f in spec["fields"]] == [f for f, _ in cls._fields_], name
        for field in spec["fields"]:
            assert getattr(cls, field["name"]).offset == field["offset"], (name, field)
            assert fields[field["name"]] == CTYPES[field["type"]], (name, field)
    assert [(s["name"], s["dtype"], s["length"]) for s in rust["step_sections"]] == list(protocol.SECTION_LAYOUT)
    commands = {
        "handshake": protocol.HANDSHAKE, "create": protocol.CREATE, "reset": protocol.RESET, "close": protocol.CLOSE,
        "describe": protocol.DESCRIBE, "snapshot": protocol.SNAPSHOT, "restore": protocol.RESTORE, "render": protocol.RENDER,
        "set_config": protocol.SET_CONFIG,
    }
    assert rust["commands"] == commands
