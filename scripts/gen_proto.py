"""Generate the Python code of the messages from proto/ with the pinned generator.

The generator is pinned in pyproject.toml (grpcio-tools, which bundles protoc, and mypy-protobuf
for typed stubs). ``--check`` regenerates into a temporary folder and fails if the committed code
in src/vind/v1/ differs, so stale generated code cannot land.

    python scripts/gen_proto.py          # regenerate src/vind/v1/*_pb2.py(i)
    python scripts/gen_proto.py --check  # exit 1 if the committed code is stale
"""

from __future__ import annotations

import argparse
import filecmp
import shutil
import sys
import sysconfig
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROTO_ROOT = ROOT / "proto"
OUT_PACKAGE = ROOT / "src" / "vind" / "v1"


def proto_files() -> list[Path]:
    return sorted((PROTO_ROOT / "vind" / "v1").glob("*.proto"))


def generate(out_root: Path) -> list[Path]:
    """Run protoc into ``out_root`` (which receives ``vind/v1/*``); returns generated files."""
    from grpc_tools import protoc  # dev dependency: the pinned generator

    plugin = Path(sysconfig.get_path("scripts")) / "protoc-gen-mypy"
    if not plugin.exists():
        sys.exit(f"gen_proto: protoc-gen-mypy not found at {plugin} (install the dev extra)")
    include = Path(protoc.__file__).parent / "_proto"
    args = [
        "protoc",
        f"--proto_path={PROTO_ROOT}",
        f"--proto_path={include}",
        f"--plugin=protoc-gen-mypy={plugin}",
        f"--python_out={out_root}",
        f"--mypy_out={out_root}",
        *[str(p.relative_to(PROTO_ROOT)) for p in proto_files()],
    ]
    code = protoc.main(args)
    if code != 0:
        sys.exit(f"gen_proto: protoc failed with exit code {code}")
    return sorted((out_root / "vind" / "v1").glob("*_pb2.py*"))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail if committed code is stale")
    ns = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        generated = generate(Path(tmp))
        names = {p.name for p in generated}
        committed = {p.name for p in OUT_PACKAGE.glob("*_pb2.py*")}
        if ns.check:
            stale = sorted(
                n
                for n in names | committed
                if n not in names
                or n not in committed
                or not filecmp.cmp(Path(tmp) / "vind" / "v1" / n, OUT_PACKAGE / n, shallow=False)
            )
            if stale:
                print("gen_proto: committed generated code is stale: " + ", ".join(stale))
                print("gen_proto: run `make proto` and commit the result")
                return 1
            print(f"gen_proto: {len(names)} generated files are up to date")
            return 0
        OUT_PACKAGE.mkdir(parents=True, exist_ok=True)
        for old in OUT_PACKAGE.glob("*_pb2.py*"):
            if old.name not in names:
                old.unlink()
        for path in generated:
            shutil.copyfile(path, OUT_PACKAGE / path.name)
        print(f"gen_proto: wrote {len(generated)} files to {OUT_PACKAGE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
