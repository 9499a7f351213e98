"""Make Debian's ROS importable from the project's venv and generate our message classes.

Run by `make` with the venv's interpreter: `python -m tracekb_ros.install`.

Debian builds rospy for the system Python (3.11, as is the venv's).  Rather than adding
all of /usr/lib/python3/dist-packages to the venv, which would let Debian's copies of
other packages leak in, the ROS modules alone are linked into `<venv>/ros`, and one
`.pth` file puts that directory on `sys.path`.  `.pth` entries come after site-packages,
so a package the venv has itself (PyYAML, say) is always the venv's own.  The message
classes are generated there by genpy from the `.srv` files in `interfaces/`, never
written by hand.
"""

from __future__ import annotations

import shutil
import sys
import sysconfig
from pathlib import Path

DIST = Path("/usr/lib/python3/dist-packages")
INTERFACES = Path(__file__).with_name("interfaces")
# What rospy, actionlib and genpy import, in Debian's module names.
MODULES = (
    "rospy", "rosgraph", "roslib", "rospkg", "rosmaster", "genpy", "genmsg", "catkin", "catkin_pkg",
    "std_msgs", "rosgraph_msgs", "roscpp", "actionlib", "actionlib_msgs", "yaml", "_yaml",
    "defusedxml", "dateutil", "docutils", "em.py", "six.py",
)
PACKAGES = ("json_prolog_msgs", "tracekb_msgs")


def site_dir(prefix: Path) -> Path:
    return prefix / "ros"


def link_modules(site: Path) -> None:
    """Link each ROS module of Debian's dist-packages into `site`."""
    site.mkdir(exist_ok=True)
    for name in MODULES:
        source, target = DIST / name, site / name
        if not source.exists():
            raise SystemExit(f"tracekb_ros.install: {source} is missing; install Debian's ROS packages (make)")
        if target.is_symlink() or target.exists():
            target.unlink()
        target.symlink_to(source)


def write_pth(site: Path) -> Path:
    pth = Path(sysconfig.get_paths()["purelib"]) / "tracekb_ros.pth"
    pth.write_text(f"{site}\n", encoding="utf-8")
    return pth


def generate(site: Path) -> None:
    """genpy's classes for every package under interfaces/, as `<site>/<package>/srv`."""
    sys.path.append(str(site))
    from genpy.generate_initpy import write_modules
    from genpy.generator import SrvGenerator

    search: dict[str, list[str]] = {}  # our services use built-in field types only
    for package in PACKAGES:
        out = site / package
        if out.exists():
            shutil.rmtree(out)
        files = sorted(str(f) for f in (INTERFACES / package / "srv").glob("*.srv"))
        srv_out = out / "srv"
        srv_out.mkdir(parents=True)
        if SrvGenerator().generate_messages(package, files, str(srv_out), search):
            raise SystemExit(f"tracekb_ros.install: genpy could not generate {package}")
        write_modules(str(srv_out))
        (out / "__init__.py").write_text("", encoding="utf-8")


def main() -> None:
    site = site_dir(Path(sys.prefix))
    link_modules(site)
    generate(site)
    pth = write_pth(site)
    print(f"ROS modules and {', '.join(PACKAGES)} in {site}, on sys.path through {pth.name}")


if __name__ == "__main__":
    main()
