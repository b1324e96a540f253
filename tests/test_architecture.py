"""The shape of the code: a one-way import graph, no private names across modules, one home
for what the model kind decides."""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("grasp_env", "critic", "agents")


def _modules() -> dict[str, pathlib.Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


MODULES = _modules()


def _imports(name: str, path: pathlib.Path) -> list[tuple[str, list[str]]]:
    """(module imported, names taken from it) for every import in the file, at any depth."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            out.append((base, [alias.name for alias in node.names]))
    return out


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {name: set() for name in MODULES}
    for name, path in MODULES.items():
        for module, names in _imports(name, path):
            for target in [f"{module}.{n}" for n in names] + [module]:
                if target in MODULES and target != name:
                    graph[name].add(target)
                    break
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, result = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                result.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return result


def test_no_module_imports_one_that_imports_it_back():
    assert _cycles(_graph()) == []


def test_the_cycle_check_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


@pytest.mark.parametrize(
    "lower, higher", [("grasp_env", "critic"), ("grasp_env", "agents"), ("critic", "agents")]
)
def test_dependencies_point_one_way(lower, higher):
    graph = _graph()
    upward = sorted(
        f"{a} -> {b}"
        for a, targets in graph.items()
        for b in targets
        if a.split(".")[0] == lower and b.split(".")[0] == higher
    )
    assert upward == []


def test_no_module_imports_another_modules_private_names():
    found = []
    for name, path in MODULES.items():
        for module, names in _imports(name, path):
            if module.split(".")[0] in PACKAGES and module != name:
                found += [
                    f"{name}: {module}.{n}"
                    for n in names
                    if n.startswith("_") and not n.endswith("__")
                ]
    assert found == []


def test_only_the_models_module_names_the_outcome_networks():
    found = []
    for name, path in MODULES.items():
        if name == "critic.models":
            continue
        text = path.read_text()
        found += [f"{name}: {cls}" for cls in ("GeometryAwareNet", "BaselineNet") if cls in text]
    assert found == []


def test_the_rig_is_data_that_imports_no_simulator():
    import subprocess
    import sys

    code = (
        "import sys; from grasp_env.dataset.presets import load_preset; "
        "from grasp_env.trial import FAST; from grasp_env.gripper import GripperConfig; "
        "from grasp_env.camera import CameraConfig; from grasp_env.objects import "
        "VALIDATION_OBJECTS; from grasp_env.outcomes import OUTCOMES; "
        "load_preset('small'); GripperConfig(max_opening=0.06); CameraConfig(); "
        "import agents.planners, agents.mining, agents.prior; agents.mining.MiningConfig(); "
        "bad = [m for m in ('pybullet', 'torch') if m in sys.modules]; print(bad)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr
