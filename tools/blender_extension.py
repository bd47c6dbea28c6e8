"""Build the Blender extension: the add-on in blender_addon/ and the stepcli wheel its manifest names, one zip.

Usage: python tools/blender_extension.py OUT_DIR   (make blender-extension writes out/stepcli_step-VERSION.zip)

The wheel is stepcli's own (pure Python, built by pip from this checkout with its timestamps fixed),
so the zip is the same bytes for the same sources. Blender installs it with
Edit > Preferences > Get Extensions > Install from Disk (docs/blender.md).
"""

import os
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ADDON = ROOT / "blender_addon"
EPOCH = 315532800  # 1980-01-01, the earliest time a zip holds: fixed, so builds are byte-identical
FILES = ("blender_manifest.toml", "LICENSE")


def manifest() -> dict:
    with open(ADDON / "blender_manifest.toml", "rb") as f:
        return tomllib.load(f)


def wheel_name() -> str:
    """The stepcli wheel the manifest must name (this checkout's version)."""
    sys.path.insert(0, str(ROOT))
    import stepcli

    return f"stepcli-{stepcli.__version__}-py3-none-any.whl"


def check_manifest(info: dict) -> None:
    """SystemExit naming what in the manifest does not match this checkout."""
    wanted = wheel_name()
    if info.get("wheels") != [f"./wheels/{wanted}"]:
        raise SystemExit(f"{ADDON / 'blender_manifest.toml'}: wheels must be ['./wheels/{wanted}'], "
                         f"not {info.get('wheels')}")
    version = wanted.split("-")[1]
    if info.get("version") != version:
        raise SystemExit(f"{ADDON / 'blender_manifest.toml'}: version {info.get('version')} is not stepcli's {version}")


def build(out_dir) -> Path:
    """Write OUT_DIR/<id>-<version>.zip; returns its path."""
    info = manifest()
    check_manifest(info)
    out = Path(out_dir) / f"{info['id']}-{info['version']}.zip"
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, SOURCE_DATE_EPOCH=str(EPOCH), PIP_DISABLE_PIP_VERSION_CHECK="1")
        done = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", tmp, str(ROOT)],
                              env=env, capture_output=True, text=True)
        if done.returncode:
            raise SystemExit(f"pip wheel failed: {done.stderr.strip().splitlines()[-1:]}")
        wheel = Path(tmp) / wheel_name()
        entries = [(name, (ADDON / name).read_bytes()) for name in FILES]
        entries += [(p.name, p.read_bytes()) for p in sorted(ADDON.glob("*.py"))]
        entries.append((f"wheels/{wheel.name}", wheel.read_bytes()))
        partial = out.with_suffix(".zip.partial")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in sorted(entries):
                entry = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
                entry.external_attr = 0o644 << 16
                entry.compress_type = zipfile.ZIP_DEFLATED
                z.writestr(entry, data)
        os.replace(partial, out)
    return out


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__.strip().splitlines()[2])
    print(build(sys.argv[1]))
