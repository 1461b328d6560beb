"""The package as ROS and pip see it.

Static checks: package.xml (format 3, a dependency for every ROS package and Python library
that ucika_ros imports), setup.cfg's script directories, the launch file, the DDS profile and
``ensure_loopback_dds``, the README/CI test command.

Install checks: build the wheel from a copy of the tree, install it into a fresh venv and look
at it the way ``ros2 run`` and ``ament_index_python`` do: ``<prefix>/share/ament_index``,
``<prefix>/share/ucika_ros``, executables in ``<prefix>/lib/ucika_ros``, and
``lib/ucika_ros/ucika --help``. The fresh venv sees the running interpreter's site-packages
through a .pth file (numpy, rclpy, ... without installing them again).
"""

from __future__ import annotations

import ast
import configparser
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "ucika_ros"

CONSOLE_SCRIPTS = {
    "fish_sim": "ucika_ros.nodes.fish_sim:main",
    "motor_driver": "ucika_ros.nodes.motor_driver:main",
    "recorder": "ucika_ros.nodes.recorder:main",
    "player": "ucika_ros.nodes.player:main",
    "heading_controller": "ucika_ros.nodes.heading_controller:main",
    "ucika": "ucika_ros.cli.main:main",
}

REQUIRED_EXEC_DEPENDS = {
    "rclpy",
    "std_msgs",
    "geometry_msgs",
    "nav_msgs",
    "sensor_msgs",
    "std_srvs",
    "trajectory_msgs",
    "visualization_msgs",
    "diagnostic_msgs",
    "rosgraph_msgs",
    "builtin_interfaces",
    "ament_index_python",
    "python3-numpy",
    "python3-scipy",
    "python3-yaml",
    "python3-matplotlib",
}

# Non-ROS Python libraries ucika_ros may import: module -> (rosdep key, pip requirement).
# Importing anything else needs an entry here, in package.xml and in setup.py.
PYTHON_LIBS = {
    "numpy": ("python3-numpy", "numpy"),
    "scipy": ("python3-scipy", "scipy"),
    "yaml": ("python3-yaml", "pyyaml"),
    "matplotlib": ("python3-matplotlib", "matplotlib"),
    "mpl_toolkits": ("python3-matplotlib", "matplotlib"),
    "tqdm": ("python3-tqdm", "tqdm"),
    "numba": ("python3-numba", "numba"),
    "mcap": ("mcap-ros2-support", "mcap"),  # rosdep has no python3-mcap; mcap-ros2-support pulls it
    "mcap_ros2": ("mcap-ros2-support", "mcap-ros2-support"),
    # no rosdep key exists for either; mcap (pulled by mcap-ros2-support) requires both
    "zstandard": ("mcap-ros2-support", "zstandard"),
    "lz4": ("mcap-ros2-support", "lz4"),
}
# The non-ROS rosdep keys of package.xml, each checked to exist, with an Ubuntu noble (Jazzy's
# platform) rule, in rosdistro's rosdep/python.yaml (github.com/ros/rosdistro, commit
# 8468e88ccd52, 2026-08-22). `rosdep install` stops at the first key it cannot resolve, so a
# new key must be checked there before it is added here.
CHECKED_ROSDEP_KEYS = {
    "python3-numpy",
    "python3-scipy",
    "python3-yaml",
    "python3-matplotlib",
    "python3-tqdm",
    "python3-numba",
    "mcap-ros2-support",
    "python3-pytest",
    "python3-hypothesis",
    "python3-rosbags-pip",
}
# ROS packages that are Python modules themselves (no .msg/.srv submodule).
ROS_PYTHON_PACKAGES = {
    "rclpy",
    "ament_index_python",
    "launch",
    "launch_ros",
    "rosidl_runtime_py",
    "rosidl_parser",
    "rosbag2_py",
    "tf2_ros",
    "message_filters",
}
ROS_INTERFACE_SUBMODULES = {"msg", "srv", "action"}


# --------------------------------------------------------------------------- static checks


def _package_xml():
    return ET.parse(REPO / "package.xml").getroot()


def _imports(paths):
    """{top-level module: set of 'module.sub' strings} for absolute imports in ``paths``."""
    found: dict[str, set[str]] = {}
    for path in paths:
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                found.setdefault(name.split(".")[0], set()).add(name)
    return found


def _classify(found):
    ros, python, unknown = set(), set(), set()
    for top, names in found.items():
        if top == PACKAGE or top in sys.stdlib_module_names or top == "__future__":
            continue
        parts = {n.split(".")[1] for n in names if "." in n}
        if top in ROS_PYTHON_PACKAGES or parts & ROS_INTERFACE_SUBMODULES:
            ros.add(top)
        elif top in PYTHON_LIBS:
            python.add(top)
        else:
            unknown.add(top)
    return ros, python, unknown


def test_package_xml_is_format_3_ament_python():
    root = _package_xml()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == PACKAGE
    assert root.findtext("license")
    assert root.find("maintainer") is not None and root.find("maintainer").get("email")
    assert root.findtext("export/build_type") == "ament_python"
    init = (REPO / PACKAGE / "__init__.py").read_text()
    version = re.search(r'__version__ = "([^"]+)"', init).group(1)
    assert root.findtext("version") == version, "package.xml and ucika_ros.__version__ differ"
    assert "python3-pytest" in {e.text for e in root.findall("test_depend")}


def test_package_xml_lists_required_exec_depends():
    exec_depends = {e.text for e in _package_xml().findall("exec_depend")}
    assert REQUIRED_EXEC_DEPENDS <= exec_depends, REQUIRED_EXEC_DEPENDS - exec_depends


def test_every_rosdep_key_was_checked_against_rosdistro():
    """Keys that are not ROS packages must be rosdistro keys (python3-zstandard and python3-lz4,
    Debian's package names, are not: rosdep install failed on them)."""
    root = _package_xml()
    keys = {
        e.text.strip()
        for tag in ("depend", "exec_depend", "build_depend", "test_depend")
        for e in root.findall(tag)
    }
    python_keys = {k for k in keys if k.startswith("python3-") or k in {v[0] for v in PYTHON_LIBS.values()}}
    assert python_keys <= CHECKED_ROSDEP_KEYS, sorted(python_keys - CHECKED_ROSDEP_KEYS)
    assert {v[0] for v in PYTHON_LIBS.values()} <= CHECKED_ROSDEP_KEYS


def test_every_import_has_a_dependency():
    """Each ROS package or Python library imported by ucika_ros/ or launch/ is in package.xml."""
    sources = sorted((REPO / PACKAGE).rglob("*.py")) + sorted((REPO / "launch").glob("*.py"))
    ros, python, unknown = _classify(_imports(sources))
    assert not unknown, (
        f"imports of {sorted(unknown)}: add a rosdep key to package.xml, the pip name to "
        "setup.py and the module to PYTHON_LIBS in this test"
    )
    exec_depends = {e.text for e in _package_xml().findall("exec_depend")}
    wanted = ros | {PYTHON_LIBS[m][0] for m in python}
    assert wanted <= exec_depends, f"package.xml lacks exec_depend {sorted(wanted - exec_depends)}"


def test_setup_cfg_sends_colcon_scripts_to_lib():
    cfg = configparser.ConfigParser(interpolation=None)
    cfg.read(REPO / "setup.cfg")
    assert cfg["develop"]["script_dir"] == "$base/lib/ucika_ros"
    assert cfg["install"]["install_scripts"] == "$base/lib/ucika_ros"


@pytest.mark.parametrize("name", ["sim.launch.py", "fleet.launch.py"])
def test_launch_file_parses_and_builds_if_launch_ros_exists(monkeypatch, tmp_path, name):
    path = REPO / "launch" / name
    tree = ast.parse(path.read_text(), filename=str(path))
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in functions
    pytest.importorskip("launch_ros", reason="launch_ros is not installed here")
    # A minimal ament prefix for get_package_share_directory.
    (tmp_path / "share/ament_index/resource_index/packages").mkdir(parents=True)
    (tmp_path / "share/ament_index/resource_index/packages" / PACKAGE).touch()
    (tmp_path / "share" / PACKAGE).mkdir()
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    import importlib.util

    spec = importlib.util.spec_from_file_location("sim_launch", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    assert len(description.entities) >= 2


def test_dds_profile_is_loopback_only():
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    root = ET.parse(REPO / "config" / "fastdds_loopback.xml").getroot()
    participant = root.find("f:participant", ns)
    assert participant.get("is_default_profile") == "true"
    assert participant.findtext("f:rtps/f:useBuiltinTransports", namespaces=ns) == "false"
    addresses = [e.text for e in root.iter("{%s}address" % ns["f"])]
    assert addresses and set(addresses) == {"127.0.0.1"}
    kinds = {e.text for e in root.iter("{%s}type" % ns["f"])}
    assert kinds <= {"UDPv4", "SHM"}


def test_conftest_set_the_loopback_environment():
    assert Path(os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"]) == REPO / "config" / "fastdds_loopback.xml"
    assert 0 < int(os.environ["ROS_DOMAIN_ID"]) <= 232
    assert os.environ["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert os.environ.get("AMENT_PREFIX_PATH")


def test_ensure_loopback_dds():
    from ucika_ros.bridge.dds import DEFAULT_DOMAIN_ID, DdsConfigError, ensure_loopback_dds

    env: dict[str, str] = {}
    values = ensure_loopback_dds(environ=env)
    assert Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).is_file()
    assert Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).name == "fastdds_loopback.xml"
    assert env["ROS_DOMAIN_ID"] == str(DEFAULT_DOMAIN_ID)
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert values.items() <= env.items()

    env = {
        "ROS_DOMAIN_ID": "7",
        "FASTRTPS_DEFAULT_PROFILES_FILE": str(REPO / "config" / "fastdds_loopback.xml"),
    }
    ensure_loopback_dds(environ=env)
    assert env["ROS_DOMAIN_ID"] == "7"
    ensure_loopback_dds(domain_id=9, environ=env)
    assert env["ROS_DOMAIN_ID"] == "9"
    env = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/nonexistent/profile.xml"}
    ensure_loopback_dds(environ=env)  # forced: the package's profile replaces another
    assert Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).name == "fastdds_loopback.xml"
    with pytest.raises(DdsConfigError):
        ensure_loopback_dds(profile="/nonexistent/profile.xml", environ={})
    with pytest.raises(DdsConfigError):
        ensure_loopback_dds(environ={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"})
    with pytest.raises(DdsConfigError):
        ensure_loopback_dds(domain_id=300, environ={})


def test_ci_runs_the_readme_test_command():
    readme = (REPO / "README.md").read_text()
    commands = re.search(r"```bash\n(.*?)```", readme, re.S).group(1).splitlines()
    first, second = (line.split("#")[0].strip() for line in commands[:2])
    assert first == "./scripts/dev run"
    assert second == "./scripts/dev test"
    ci = (REPO / ".ci" / "run").read_text()
    assert re.search(rf"^{re.escape(second)}\b", ci, re.M), ".ci/run must call the README's test command"
    assert os.access(REPO / ".ci" / "run", os.X_OK) and os.access(REPO / "scripts" / "dev", os.X_OK)


# --------------------------------------------------------------------------- wheel and venv


def _run(cmd, **kwargs):
    kwargs.setdefault("capture_output", True)
    kwargs.setdefault("text", True)
    kwargs.setdefault("timeout", 300)
    result = subprocess.run([str(c) for c in cmd], **kwargs)
    assert result.returncode == 0, f"{cmd} failed ({result.returncode}):\n{result.stdout}\n{result.stderr}"
    return result


def _has_bdist_wheel() -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec("setuptools.command.bdist_wheel") is not None
    except ImportError:
        return False


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """Build the wheel from a copy of the tree (no build/ or egg-info in the checkout)."""
    src = tmp_path_factory.mktemp("src") / PACKAGE
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("setup.py", "setup.cfg", "pyproject.toml", "package.xml", "README.md", "LICENSE"):
        if (REPO / name).exists():
            shutil.copy2(REPO / name, src / name)
    for name in ("resource", "config", "launch", "urdf", "foxglove", PACKAGE):
        shutil.copytree(REPO / name, src / name, ignore=ignore)
    dist = tmp_path_factory.mktemp("dist")
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--disable-pip-version-check", "-w", dist]
    if _has_bdist_wheel():
        cmd.append("--no-build-isolation")  # no download when setuptools >= 70.1 is here
    _run(cmd + [f"{src}{os.sep}"], cwd=src, stdin=subprocess.DEVNULL)
    (built,) = dist.glob("ucika_ros-*.whl")
    return built


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> Path:
    """A fresh venv with the wheel installed (--no-deps); it sees our site-packages via .pth."""
    prefix = tmp_path_factory.mktemp("venv") / "v"
    _run([sys.executable, "-m", "venv", "--without-pip", prefix])
    python = prefix / "bin" / "python"
    purelib = _run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip()
    outer = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    Path(purelib, "_outer_site.pth").write_text("".join(f"{p}\n" for p in sorted(outer)))
    _run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            python,
            "install",
            "--no-deps",
            "--no-index",
            "--disable-pip-version-check",
            wheel,
        ],
        stdin=subprocess.DEVNULL,
    )
    return prefix


def _venv_env(prefix: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["AMENT_PREFIX_PATH"] = str(prefix)
    env["PATH"] = f"{prefix / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
    return env


def test_wheel_contents(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    data = f"ucika_ros-{wheel.name.split('-')[1]}.data/data"
    expected = [
        f"{data}/share/ament_index/resource_index/packages/{PACKAGE}",
        f"{data}/share/{PACKAGE}/package.xml",
        f"{data}/share/{PACKAGE}/config/ucika1.yaml",
        f"{data}/share/{PACKAGE}/config/fastdds_loopback.xml",
        f"{data}/share/{PACKAGE}/launch/sim.launch.py",
        f"{data}/share/{PACKAGE}/urdf/ucika1.urdf",
        f"{data}/share/{PACKAGE}/foxglove/ucika1_layout.json",
        f"{PACKAGE}/config/ucika1.yaml",
        f"{PACKAGE}/config/fastdds_loopback.xml",
        f"{PACKAGE}/bridge/dds.py",
    ] + [f"{data}/lib/{PACKAGE}/{name}" for name in CONSOLE_SCRIPTS]
    for sub in ("profiles", "tank"):
        for extra in sorted((REPO / "config" / sub).glob("*.yaml")):
            expected.append(f"{data}/share/{PACKAGE}/config/{sub}/{extra.name}")
            expected.append(f"{PACKAGE}/config/{sub}/{extra.name}")
    assert any("/profiles/" in name for name in expected)
    missing = [name for name in expected if name not in names]
    assert not missing, missing
    assert not any(name.startswith("test/") for name in names)


def test_wheel_entry_points(wheel):
    with zipfile.ZipFile(wheel) as zf:
        (ep_name,) = [n for n in zf.namelist() if n.endswith(".dist-info/entry_points.txt")]
        cfg = configparser.ConfigParser()
        cfg.read_string(zf.read(ep_name).decode())
        metadata = zf.read(ep_name.replace("entry_points.txt", "METADATA")).decode()
    assert dict(cfg["console_scripts"]) == CONSOLE_SCRIPTS
    requires = re.findall(r"^Requires-Dist: ([A-Za-z0-9_.-]+)(.*)$", metadata, re.M)
    hard = {name.lower() for name, rest in requires if "extra ==" not in rest}
    assert {"numpy", "scipy", "pyyaml", "matplotlib", "mcap", "mcap-ros2-support", "tqdm"} <= hard
    assert not any(name.startswith("ros-") or name == "rclpy" for name in hard), hard
    extras = set(re.findall(r"^Provides-Extra: (\S+)", metadata, re.M))
    assert {"ros", "test"} <= extras


@pytest.mark.parametrize("name", sorted(CONSOLE_SCRIPTS))
def test_entry_point_target_is_importable_when_installed(venv, name):
    module, function = CONSOLE_SCRIPTS[name].split(":")
    source = REPO / Path(*module.split(".")).with_suffix(".py")
    if not source.exists():
        pytest.xfail(f"{source.relative_to(REPO)} is not written yet")
    code = (
        "import importlib, sys\n"
        f"m = importlib.import_module({module!r})\n"
        f"assert callable(getattr(m, {function!r})), 'no {function}()'\n"
        f"assert m.__file__.startswith(sys.prefix), m.__file__\n"
    )
    _run([venv / "bin" / "python", "-c", code], env=_venv_env(venv), cwd=venv)


def test_installed_layout_is_what_ros2_run_uses(venv):
    env = _venv_env(venv)
    code = (
        "import os\n"
        "from ament_index_python.packages import get_package_prefix, get_package_share_directory\n"
        f"prefix = get_package_prefix({PACKAGE!r})\n"
        f"share = get_package_share_directory({PACKAGE!r})\n"
        # ros2run.api.get_executable_path: executable files in <prefix>/lib/<package>
        f"base = os.path.join(prefix, 'lib', {PACKAGE!r})\n"
        "exes = sorted(f for f in os.listdir(base) if os.access(os.path.join(base, f), os.X_OK))\n"
        "print(prefix); print(share); print(' '.join(exes))\n"
    )
    prefix, share, exes = _run([venv / "bin" / "python", "-c", code], env=env, cwd=venv).stdout.splitlines()
    assert Path(prefix) == venv
    assert Path(share) == venv / "share" / PACKAGE
    assert set(exes.split()) >= set(CONSOLE_SCRIPTS)
    for name in (
        "package.xml",
        "config/ucika1.yaml",
        "config/fastdds_loopback.xml",
        "launch/sim.launch.py",
        "urdf/ucika1.urdf",
        "foxglove/ucika1_layout.json",
        "config/profiles/paper.yaml",
        "config/profiles/physical.yaml",
        "config/profiles/calibrated.yaml",
    ):
        assert (venv / "share" / PACKAGE / name).is_file(), name


def test_installed_package_finds_its_files(venv):
    env = _venv_env(venv)
    code = (
        "import ucika_ros, sys\n"
        "from ucika_ros.bridge.dds import ensure_loopback_dds, find_loopback_profile\n"
        "env = {}; ensure_loopback_dds(environ=env)\n"
        "print(ucika_ros.__file__); print(env['FASTRTPS_DEFAULT_PROFILES_FILE'])\n"
        "try:\n"
        "    from ucika_ros.model.parameters import default_config_path\n"
        "    print(default_config_path())\n"
        "except ImportError:\n"
        "    print('')\n"
        "from ucika_ros.model.parameters import PROFILE_NAMES, load_parameters, load_profile, profile_path\n"
        "for name in PROFILE_NAMES:\n"
        "    print(profile_path(name), load_profile(name).profile)\n"
        "print(load_parameters().profile)\n"
    )
    lines = _run([venv / "bin" / "python", "-c", code], env=env, cwd=venv).stdout.splitlines()
    module, profile, config = lines[:3]
    assert Path(module).is_relative_to(venv)
    assert Path(profile).is_relative_to(venv) and Path(profile).is_file()
    if config:
        assert Path(config).is_relative_to(venv) and Path(config).is_file()
    profiles = [line.split() for line in lines[3:-1]]
    assert [name for _, name in profiles] == ["paper", "physical", "calibrated"]
    for path, name in profiles:
        assert Path(path).is_relative_to(venv) and Path(path).name == f"{name}.yaml", path
    assert lines[-1] == "calibrated"


def test_installed_ucika_help_runs_via_lib(venv):
    exe = venv / "lib" / PACKAGE / "ucika"
    assert os.access(exe, os.X_OK)
    result = _run([exe, "--help"], env=_venv_env(venv), cwd=venv)
    assert "usage: ucika" in result.stdout


def test_launcher_passes_arguments_and_status(venv, tmp_path):
    """The launcher runs <prefix>/bin/<name> with the same argv and exit status (via a symlink too)."""
    (tmp_path / "lib" / PACKAGE).mkdir(parents=True)
    (tmp_path / "bin").mkdir()
    launcher = tmp_path / "lib" / PACKAGE / "ucika"
    shutil.copy2(venv / "lib" / PACKAGE / "ucika", launcher)
    fake = tmp_path / "bin" / "ucika"
    fake.write_text('#!/bin/sh\nprintf "%s|" "$@"\nexit 3\n')
    fake.chmod(0o755)
    link = tmp_path / "elsewhere"
    link.symlink_to(launcher)
    for exe in (launcher, link):
        result = subprocess.run([exe, "a b", "--x"], capture_output=True, text=True, timeout=30)
        assert (result.returncode, result.stdout) == (3, "a b|--x|")
    fake.unlink()
    result = subprocess.run([launcher], capture_output=True, text=True, timeout=30)
    assert result.returncode == 127 and "missing" in result.stderr


def test_uninstall_removes_the_layout(venv, wheel):
    _run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            venv / "bin" / "python",
            "uninstall",
            "-y",
            "--disable-pip-version-check",
            PACKAGE,
        ],
        stdin=subprocess.DEVNULL,
    )
    assert not (venv / "lib" / PACKAGE / "ucika").exists()
    assert not (venv / "share" / PACKAGE / "package.xml").exists()
    assert not (venv / "share/ament_index/resource_index/packages" / PACKAGE).exists()
    # Put it back for any test that runs later in this module.
    _run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            venv / "bin" / "python",
            "install",
            "--no-deps",
            "--no-index",
            "--disable-pip-version-check",
            wheel,
        ],
        stdin=subprocess.DEVNULL,
    )


def test_every_imported_python_lib_is_a_pip_requirement(wheel):
    sources = sorted((REPO / PACKAGE).rglob("*.py"))
    _, python, _ = _classify(_imports(sources))
    with zipfile.ZipFile(wheel) as zf:
        (meta,) = [n for n in zf.namelist() if n.endswith(".dist-info/METADATA")]
        metadata = zf.read(meta).decode()
    hard = {
        name.lower()
        for name, rest in re.findall(r"^Requires-Dist: ([A-Za-z0-9_.-]+)(.*)$", metadata, re.M)
        if "extra ==" not in rest
    }
    wanted = {PYTHON_LIBS[m][1] for m in python}
    assert wanted <= hard, f"setup.py install_requires lacks {sorted(wanted - hard)}"


def test_colcon_style_install_puts_console_scripts_in_lib(tmp_path):
    """What `colcon build` (no --symlink-install) runs: `setup.py ... install`, no launchers."""
    pytest.importorskip("setuptools")
    src = tmp_path / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("setup.py", "setup.cfg", "package.xml", "README.md"):
        if (REPO / name).exists():
            shutil.copy2(REPO / name, src / name)
    for name in ("resource", "config", "launch", "urdf", "foxglove", PACKAGE):
        shutil.copytree(REPO / name, src / name, ignore=ignore)
    build, install = tmp_path / "build", tmp_path / "install"
    build.mkdir()
    purelib = Path(sysconfig.get_paths(vars={"base": str(install), "platbase": str(install)})["purelib"])
    purelib.mkdir(parents=True)
    env = dict(os.environ, PYTHONPATH=str(purelib), PYTHONWARNINGS="ignore")
    _run(
        [
            sys.executable,
            "setup.py",
            "egg_info",
            "--egg-base",
            build,
            "build",
            "--build-base",
            build / "build",
            "install",
            "--prefix",
            install,
            "--record",
            build / "install.log",
            "--single-version-externally-managed",
        ],
        cwd=src,
        env=env,
        stdin=subprocess.DEVNULL,
    )
    for name in CONSOLE_SCRIPTS:
        exe = install / "lib" / PACKAGE / name
        assert os.access(exe, os.X_OK), name
        assert exe.read_text().startswith("#!") and "/bin/sh" not in exe.read_text().splitlines()[0]
    assert not (install / "bin").exists()
    assert (install / "share/ament_index/resource_index/packages" / PACKAGE).is_file()
    assert (install / "share" / PACKAGE / "config" / "ucika1.yaml").is_file()
    assert (purelib / PACKAGE / "config" / "ucika1.yaml").is_file()
    for name in ("paper", "physical", "calibrated"):
        assert (install / "share" / PACKAGE / "config" / "profiles" / f"{name}.yaml").is_file()
        assert (purelib / PACKAGE / "config" / "profiles" / f"{name}.yaml").is_file()


@pytest.mark.ros
def test_ros_fixtures_round_trip(ros_context, ros_executor, spin_until, ros_domain_id):
    """conftest's fixtures: a fresh context on the per-run domain, pub/sub over loopback DDS."""
    import rclpy
    from std_msgs.msg import String

    assert ros_context.ok() and ros_context.get_domain_id() == ros_domain_id != 0
    node = rclpy.create_node("fixture_check", context=ros_context)
    try:
        received = []
        node.create_subscription(String, "fixture_check", lambda msg: received.append(msg.data), 10)
        pub = node.create_publisher(String, "fixture_check", 10)
        ros_executor.add_node(node)
        assert spin_until(ros_executor, lambda: pub.get_subscription_count() > 0, timeout=5.0)
        pub.publish(String(data="hello"))
        assert spin_until(ros_executor, lambda: received, timeout=5.0)
        assert received == ["hello"]
    finally:
        node.destroy_node()


def test_launch_file_against_stub_launch_and_the_installed_share(venv, monkeypatch):
    """Without launch_ros here: run generate_launch_description() on recording stand-ins."""
    import importlib.util
    import types

    class Recorded:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    kinds = {
        "launch": ["LaunchDescription"],
        "launch.actions": ["DeclareLaunchArgument", "OpaqueFunction", "SetEnvironmentVariable"],
        "launch.conditions": ["IfCondition"],
        "launch.substitutions": ["EnvironmentVariable", "LaunchConfiguration"],
        "launch_ros": [],
        "launch_ros.actions": ["Node"],
    }
    for module_name, classes in kinds.items():
        module = types.ModuleType(module_name)
        for cls in classes:
            setattr(module, cls, type(cls, (Recorded,), {}))
        monkeypatch.setitem(sys.modules, module_name, module)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(venv))
    path = venv / "share" / PACKAGE / "launch" / "sim.launch.py"
    spec = importlib.util.spec_from_file_location("sim_launch_stub", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    (entities,) = module.generate_launch_description().args
    # The nodes are made once the arguments are known (OpaqueFunction): `profile` is passed
    # to them only when given, after the params file so that it replaces the file's line.
    (opaque,) = [e for e in entities if type(e).__name__ == "OpaqueFunction"]

    def nodes_for(**arguments):
        context = types.SimpleNamespace(launch_configurations=arguments)
        return opaque.kwargs["function"](context)

    for given in ("paper", "physical"):
        for node in nodes_for(profile=given):
            file_, overrides = node.kwargs["parameters"]
            assert file_.args == ("params_file",) and overrides["profile"] == given
            assert overrides["use_sim_time"].args == ("use_sim_time",)
    for arguments in ({"profile": ""}, {}):
        for node in nodes_for(**arguments):
            assert "profile" not in node.kwargs["parameters"][1]  # the file's line holds
    nodes = nodes_for()
    assert {n.kwargs["executable"] for n in nodes} == {"fish_sim", "motor_driver"}
    assert all(n.kwargs["package"] == PACKAGE for n in nodes)
    assert {n.kwargs["executable"] for n in nodes} <= set(CONSOLE_SCRIPTS)
    defaults = {
        e.args[0]: e.kwargs.get("default_value")
        for e in entities
        if type(e).__name__ == "DeclareLaunchArgument"
    }
    assert Path(defaults["params_file"]) == venv / "share" / PACKAGE / "config" / "ucika1.yaml"
    assert Path(defaults["params_file"]).is_file()
    # The launch file leaves DDS to the nodes' rule (a profile variable set here would read
    # as the user's setup); its `dds` argument is UCIKA_DDS, by default the environment's.
    (env_action,) = [e for e in entities if type(e).__name__ == "SetEnvironmentVariable"]
    assert env_action.args[0] == "UCIKA_DDS" and env_action.args[1].args == ("dds",)
    assert defaults["dds"].args == ("UCIKA_DDS",) and defaults["dds"].kwargs == {"default_value": ""}
    assert defaults["profile"] == ""
    from ucika_ros.model.parameters import PROFILE_NAMES

    (profile_arg,) = [
        e for e in entities if type(e).__name__ == "DeclareLaunchArgument" and e.args[0] == "profile"
    ]
    assert all(name in profile_arg.kwargs["description"] for name in PROFILE_NAMES)
