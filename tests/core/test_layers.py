"""The layers import downwards only, and LeRobot itself only through the compat layer.

Read from the source (every `import`, including those inside functions, and every
`importlib.import_module("...")` of a literal name), so the check needs nothing installed.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

SOURCE_ROOTS = {
    "lerobot_dvrk": REPO / "lerobot_dvrk",
    "lerobot_dvrk_conversion": REPO / "conversion" / "lerobot_dvrk_conversion",
    "lerobot_policy_dvrk": REPO / "policies" / "lerobot_policy_dvrk",
    "lerobot_env_dvrk": REPO / "envs" / "lerobot_env_dvrk",
    "lerobot_robot_dvrk": REPO / "robot" / "lerobot_robot_dvrk",
    "lerobot_teleoperator_dvrk": REPO / "teleoperator" / "lerobot_teleoperator_dvrk",
}

LAYERS = {  # layer -> module prefixes, most specific first in `layer_of`
    "compat": ("lerobot_dvrk.core.lerobot_compat",),
    "core": ("lerobot_dvrk.core", "lerobot_dvrk"),
    "conversion": ("lerobot_dvrk_conversion",),
    "policies": ("lerobot_policy_dvrk",),
    "evaluation": ("lerobot_dvrk.evaluation",),
    "training": ("lerobot_dvrk.training",),
    "env": ("lerobot_env_dvrk",),
    "robot": ("lerobot_robot_dvrk",),
    "teleoperator": ("lerobot_teleoperator_dvrk",),
    "cli": ("lerobot_dvrk.cli",),
}

MAY_IMPORT = {
    "compat": {"compat"},
    "core": {"core", "compat"},
    "conversion": {"core", "compat", "conversion"},
    "policies": {"core", "compat", "policies"},
    "evaluation": {"core", "compat", "conversion", "policies", "robot", "evaluation"},
    "training": {"core", "compat", "conversion", "policies", "evaluation", "training"},
    "env": {"core", "compat", "policies", "evaluation", "env"},
    "robot": {"core", "compat", "robot"},
    "teleoperator": {"core", "compat", "robot", "teleoperator"},
    "cli": set(LAYERS),
}


def layer_of(module: str) -> str | None:
    """The layer of a first-party module, None for anything else."""
    best = None
    for layer, prefixes in LAYERS.items():
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and (
                best is None or len(prefix) > len(best[1])
            ):
                best = (layer, prefix)
    return None if best is None else best[0]


def module_name(root_package: str, path: Path) -> str:
    parts = path.relative_to(SOURCE_ROOTS[root_package]).with_suffix("").parts
    parts = parts[:-1] if parts[-1] == "__init__" else parts
    return ".".join((root_package, *parts))


def imported_modules(path: Path, module: str) -> set[str]:
    """Every module `path` imports (relative imports resolved against `module`)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                found.add(".".join([*base, node.module] if node.module else base))
            else:
                found.add(node.module)
        elif (
            isinstance(node, ast.Call)
            and getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
        ):
            found.add(node.args[0].value)
    return found


def package_modules() -> list[tuple[str, Path]]:
    return [
        (module_name(root, path), path)
        for root, folder in SOURCE_ROOTS.items()
        for path in sorted(folder.rglob("*.py"))
    ]


def test_every_package_module_has_a_layer():
    assert package_modules(), "no package source found"
    assert [m for m, _ in package_modules() if layer_of(m) is None] == []


@pytest.mark.parametrize("module,path", package_modules(), ids=lambda v: v if isinstance(v, str) else "")
def test_imports_run_downwards(module, path):
    layer = layer_of(module)
    wrong = sorted(
        f"{imported} ({layer_of(imported)})"
        for imported in imported_modules(path, module)
        if layer_of(imported) is not None and layer_of(imported) not in MAY_IMPORT[layer]
    )
    assert wrong == [], f"{module} ({layer}) may import only {sorted(MAY_IMPORT[layer])}"


def _imports_lerobot(path: Path, module: str) -> list[str]:
    return sorted(m for m in imported_modules(path, module) if m == "lerobot" or m.startswith("lerobot."))


def test_only_the_compat_layer_imports_lerobot():
    offenders = {
        module: _imports_lerobot(path, module)
        for module, path in package_modules()
        if layer_of(module) != "compat" and _imports_lerobot(path, module)
    }
    assert offenders == {}


ONLY_IMPORTED_UNDER = {"rosbags": "lerobot_dvrk_conversion.bags", "datatrove": "lerobot_dvrk_conversion.bags"}
"""Third-party packages one part of the source keeps to itself: the bag reader, the distributed engine."""


def test_rosbags_and_datatrove_are_imported_by_the_bag_converter_only():
    offenders = {
        module: sorted(found)
        for module, path in package_modules()
        if (
            found := {
                m
                for m in imported_modules(path, module)
                if m.split(".")[0] in ONLY_IMPORTED_UNDER
                and not module.startswith(ONLY_IMPORTED_UNDER[m.split(".")[0]])
            }
        )
    }
    assert offenders == {}


def test_tests_and_benchmarks_reach_lerobot_through_the_compat_layer():
    scripts = [*sorted((REPO / "tests").rglob("*.py")), *sorted((REPO / "benchmarks").rglob("*.py"))]
    offenders = {str(p.relative_to(REPO)): _imports_lerobot(p, "tests") for p in scripts}
    assert {k: v for k, v in offenders.items() if v} == {}


def test_the_checker_sees_a_violation(tmp_path):
    """The parser finds function-level, relative and import_module imports (so the checks can fail)."""
    source = tmp_path / "probe.py"
    source.write_text(
        "import importlib\n"
        "def f():\n    from lerobot.datasets import utils\n"
        "from .pose_codec import PoseCodec\n"
        "importlib.import_module('lerobot_dvrk.training.reproduce')\n"
    )
    found = imported_modules(source, "lerobot_policy_dvrk.probe")
    assert {"lerobot.datasets", "lerobot_policy_dvrk.pose_codec", "lerobot_dvrk.training.reproduce"} <= found
    assert layer_of("lerobot_dvrk.training.reproduce") not in MAY_IMPORT["policies"]
