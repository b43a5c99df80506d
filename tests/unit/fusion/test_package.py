"""vind.fusion is pure computation: importing it loads neither protobuf nor ZeroMQ."""

from __future__ import annotations

import subprocess
import sys


def test_fusion_imports_without_protobuf_or_zmq() -> None:
    code = (
        "import sys, vind.fusion, vind.fusion.plan\n"
        "bad = sorted(m for m in ('google.protobuf', 'zmq', 'vind.v1', 'vind.transport') "
        "if m in sys.modules)\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
