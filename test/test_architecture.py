"""The shape the code keeps: imports point down only, no module and no function grows past what a
newcomer reads at once. Read from the source (ast), nothing is imported or run."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CODE = sorted(path for folder in ("sins_ukf_core", "sins_ukf_ros", "bench")
              for path in (ROOT / folder).rglob("*.py"))
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 60
LONG_REASON = "Longer than 60 lines because"
"""A function may be longer if its docstring says why, with these words."""


def _imports(path: Path) -> set[str]:
    """The absolute module names ``path`` imports (relative imports resolved)."""
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parent + ([base] if base else []))
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return names


def _module(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts)


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


ROOMS = ("sins_ukf_core.sim", "sins_ukf_core.study")
FILTER_MODULES = [p for p in CODE if _under(_module(p), "sins_ukf_core")
                  and not any(_under(_module(p), room) for room in ROOMS)]
ROS_FREE = [p for p in CODE if _under(_module(p), "sins_ukf_core")] + [
    p for p in CODE if _module(p) in ("sins_ukf_ros.params", "sins_ukf_ros.param_manuals",
                                      "sins_ukf_ros.runner", "sins_ukf_ros.runner_aiding",
                                      "sins_ukf_ros.conversions", "sins_ukf_ros.aiding_conversions",
                                      "sins_ukf_ros.cdr", "sins_ukf_ros.cdr_navsatfix",
                                      "sins_ukf_ros.replay_core", "sins_ukf_ros.demo_checks",
                                      "sins_ukf_ros.console", "sins_ukf_ros.tf_mounting",
                                      "sins_ukf_ros.map_frame", "sins_ukf_ros.geo_service",
                                      "sins_ukf_ros.realtime")
    or _under(_module(p), "sins_ukf_ros.bags") or _under(_module(p), "sins_ukf_ros.inputs")]


@pytest.mark.parametrize("path", FILTER_MODULES, ids=_module)
def test_the_filter_knows_nothing_of_the_simulator_the_study_or_ros(path):
    imported = _imports(path)
    for forbidden in ("sins_ukf_core.sim", "sins_ukf_core.study", "sins_ukf_ros", "rclpy", "rosbags"):
        assert not any(_under(name, forbidden) for name in imported), f"{_module(path)} imports {forbidden}"


@pytest.mark.parametrize("path", ROS_FREE, ids=_module)
def test_the_core_the_runner_and_the_bag_tools_run_without_rclpy(path):
    assert not any(_under(name, "rclpy") for name in _imports(path)), f"{_module(path)} imports rclpy"
    if _under(_module(path), "sins_ukf_core"):
        assert not any(_under(name, "sins_ukf_ros") for name in _imports(path))


@pytest.mark.parametrize("path", CODE, ids=_module)
def test_modules_and_functions_stay_readable(path):
    text = path.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= MAX_MODULE_LINES, f"{_module(path)}: {len(text.splitlines())} lines"
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            length = node.end_lineno - node.lineno + 1
            if length > MAX_FUNCTION_LINES:
                assert LONG_REASON in (ast.get_docstring(node) or ""), (
                    f"{_module(path)}.{node.name}: {length} lines; split it or say why in its docstring "
                    f"({LONG_REASON} ...)")


def _module_name(path: Path) -> str:
    """The importable name of ``path``: a package's ``__init__.py`` is the package."""
    name = _module(path)
    return name.removesuffix(".__init__")


def _import_graph() -> dict[str, set[str]]:
    """Each module of the packages -> the modules of the packages it imports, wherever in it (a
    function-level import is as much an import as one at the top: it only runs later). ``from X
    import a`` is an import of ``X.a`` when that is a module, else of ``X`` (the package's
    ``__init__`` or the module that defines ``a``); ``import X.Y`` of ``X.Y``. Imports under ``if
    TYPE_CHECKING:`` are left out: they name types for annotations and never run."""
    modules = {_module_name(path): path for path in CODE}
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        tree = ast.parse(path.read_text(encoding="utf-8"))
        typing_only = {id(inner) for node in ast.walk(tree) if isinstance(node, ast.If)
                       and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING")
                       for inner in ast.walk(node)}
        targets = set()
        for node in (node for node in ast.walk(tree) if id(node) not in typing_only):
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")
                    base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
                targets.update(f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                               for alias in node.names)
        graph[name] = {target for target in targets if target in modules and target != name}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """One import cycle of ``graph`` (its modules in order, the first repeated at the end), or []:
    a depth-first search that meets a module still on its path."""
    done: set[str] = set()
    for root in sorted(graph):
        path, stack = [], [(root, iter(sorted(graph[root])))]
        on_path = {root}
        path.append(root)
        while stack:
            module, targets = stack[-1]
            target = next(targets, None)
            if target is None:
                stack.pop()
                on_path.discard(path.pop())
                done.add(module)
            elif target in on_path:
                return path[path.index(target):] + [target]
            elif target not in done:
                stack.append((target, iter(sorted(graph[target]))))
                on_path.add(target)
                path.append(target)
    return []


def test_no_module_imports_itself_through_others():
    """No import circle: ``a`` imports ``b`` imports ``a`` makes their import order matter (one of
    them sees the other half-initialised) and hides which one builds on which."""
    cycle = _cycle(_import_graph())
    assert not cycle, " -> ".join(cycle)


def test_the_cycle_search_finds_a_circle():
    """The search itself: a circle three modules round is found, a diamond is not a circle."""
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b", "c"}, "b": {"d"}, "c": {"d"}, "d": set()}) == []


ROS_LAYER = [p for p in CODE if _under(_module(p), "sins_ukf_ros")]
ESTIMATOR_INTERNALS = frozenset({"model", "filter", "gate", "timeline", "startup", "self_aiding", "ceilings",
                                 "c_en", "q_en", "origin_r_e"})
"""Attributes of the estimator that are its own workings, not its API: the ROS layer asks for what it
needs through public operations (``world`` for the frame's conversions, ``imu_role`` and
``filter_states`` for the model in use, ``initialize_at_pose``, ...)."""


def _estimator_touches(source: str) -> list[str]:
    """``name.attr`` of each underscore or internal attribute (:data:`ESTIMATOR_INTERNALS`) read or
    written on an estimator in ``source``: on ``<anything>.estimator``, on a name bound to one (``e =
    self.estimator``, also in a tuple), on a parameter or name annotated ``Estimator`` or named
    ``estimator``, or on a name bound to a call of a class named ``*Estimator``."""
    tree = ast.parse(source)

    def is_estimator(node: ast.AST) -> bool:
        if isinstance(node, ast.Attribute):
            return node.attr == "estimator"
        if isinstance(node, ast.Call):
            func = node.func
            return (func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")).endswith(
                "Estimator")
        return False

    names = {"estimator"}
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign):
            for target in node.targets:
                values = node.value.elts if isinstance(node.value, ast.Tuple) else []
                pairs = ([(target, node.value)] if not isinstance(target, ast.Tuple) else
                         zip(target.elts, values, strict=False))
                names.update(t.id for t, v in pairs if isinstance(t, ast.Name) and is_estimator(v))
        elif isinstance(node, ast.arg | ast.AnnAssign) and node.annotation is not None:
            if ast.unparse(node.annotation).strip("'\"").endswith("Estimator"):
                target = node.arg if isinstance(node, ast.arg) else getattr(node.target, "id", "")
                names.add(target)
    touched = []
    for node in ast.walk(tree):
        internal = isinstance(node, ast.Attribute) and (node.attr.startswith("_")
                                                        or node.attr in ESTIMATOR_INTERNALS)
        if internal:
            base = node.value
            if is_estimator(base) or (isinstance(base, ast.Name) and base.id in names):
                touched.append(f"{ast.unparse(base)}.{node.attr}")
    return touched


@pytest.mark.parametrize("path", ROS_LAYER, ids=_module)
def test_the_ros_layer_touches_no_internal_of_the_estimator(path):
    """The runner, the node and the bag tools use the estimator's public operations only (issue 25
    item 4): its underscore attributes and its workings (:data:`ESTIMATOR_INTERNALS`) stay its own."""
    touched = _estimator_touches(path.read_text(encoding="utf-8"))
    assert not touched, f"{_module(path)} touches {', '.join(sorted(set(touched)))}"


def test_the_estimator_scan_finds_each_way_of_reaching_in():
    """The scan itself: each way of reaching an internal is found, a public attribute is not."""
    source = """
e = self.runner.estimator
options, est = runner.options, runner.estimator
fresh = SmoothingEstimator(config)
def at(t, e2: Estimator, other: int):
    return e2._replay, other.model
a = e.c_en, est.model, fresh._counted_outcome, runner.estimator.q_en, estimator.gate
b = e.world, est.solution(), runner.estimator.t, runner.model
"""
    assert sorted(_estimator_touches(source)) == sorted([
        "e2._replay", "e.c_en", "est.model", "fresh._counted_outcome", "runner.estimator.q_en",
        "estimator.gate"])
