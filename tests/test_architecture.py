"""Imports point one way: geometry <- planning; dialects <- mission <- link, sim; the CLI on
top; and no module imports another that imports it back (lazily or not)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest


def modules_loaded_by(statement: str) -> set[str]:
    code = f"import sys; {statement}; print('\\n'.join(sorted(sys.modules)))"
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    return set(result.stdout.split())


@pytest.mark.parametrize("package", ["mavplan.geometry", "mavplan.planning"])
def test_algorithms_load_neither_pyproj_nor_pymavlink_nor_link_code(package):
    loaded = modules_loaded_by(f"import {package}")
    forbidden = {"pyproj", "pymavlink", "mavplan.link", "mavplan.mission", "mavplan.sim", "yaml"}
    assert not {m for m in loaded if m.split(".")[0] in {"pyproj", "pymavlink"} or m in forbidden}


def test_link_code_does_not_import_planning_or_geometry():
    loaded = modules_loaded_by("import mavplan.link")
    assert not {
        m
        for m in loaded
        if m.startswith(("mavplan.planning", "mavplan.geometry", "mavplan.pipeline"))
    }


def test_importing_the_package_loads_nothing_heavy():
    loaded = modules_loaded_by("import mavplan")
    assert not {m for m in loaded if m.split(".")[0] in {"numpy", "pyproj", "pymavlink", "mavsdk"}}


def _imports_of(path: Path, module: str) -> set[str]:
    """Every mavplan module ``path`` imports, wherever the import is (top level, inside a
    function, or under ``TYPE_CHECKING``): a lazy import is still a dependency."""
    import ast

    package = module.rsplit(".", 1)[0] if path.name != "__init__.py" else module
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                name = f"{base}.{node.module}" if node.module else base
            else:
                name = node.module or ""
            found.add(name)
            found.update(f"{name}.{alias.name}" for alias in node.names)
    return {m for m in found if m.startswith("mavplan")}


def _module_graph() -> dict[str, set[str]]:
    root = Path(__file__).resolve().parent.parent / "mavplan"
    modules = {}
    for path in root.rglob("*.py"):
        parts = path.relative_to(root.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = path
    # ``from mavplan import geometry`` names the root package, but only its submodule is a
    # dependency: the root's own body imports nothing at run time (its names load lazily, and
    # its TYPE_CHECKING imports exist for type checkers only), so it is no edge of the graph.
    return {
        name: {m for m in _imports_of(path, name) if m in modules and m not in (name, "mavplan")}
        for name, path in modules.items()
    }


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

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
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def _within_package(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """Only the edges between modules of one package (its ``__init__`` counts as one of them:
    a module that imports its own package's ``__init__``, which imports it, is a cycle)."""
    packages = {m.rsplit(".", 1)[0] for m in graph if "." in m}

    def package(m: str) -> str:
        return m if m in packages else m.rsplit(".", 1)[0]

    return {v: {w for w in ws if package(w) == package(v)} for v, ws in graph.items()}


#: Cycles tolerated for now (none: add one only with the issue that removes it).
KNOWN_CYCLES: list[list[str]] = []


def test_no_import_cycles_inside_a_package():
    graph = _within_package(_module_graph())
    cycles = [c for c in _cycles(graph) if c not in KNOWN_CYCLES]
    assert cycles == [], f"import cycles (lazy imports count): {cycles}"


def test_no_import_cycles_between_modules_of_different_packages_either():
    cycles = [c for c in _cycles(_module_graph()) if c not in KNOWN_CYCLES]
    assert cycles == [], f"import cycles (lazy imports count): {cycles}"


def test_the_cycle_finder_finds_a_lazy_cycle():
    assert _cycles({"a.x": {"a.y"}, "a.y": {"a.x"}, "a.z": set()}) == [["a.x", "a.y"]]


PLOTTING = {"matplotlib", "plotly", "simplekml"}


def test_cli_and_the_views_load_no_plotting_library_until_a_figure_is_asked_for():
    loaded = modules_loaded_by(
        "import mavplan.cli, mavplan.outputs, mavplan.views.build, mavplan.views.figure, "
        "mavplan.views.html, mavplan.views.kml, mavplan.views.geojson, mavplan.views.show"
    )
    assert not {m for m in loaded if m.split(".")[0] in PLOTTING}


def test_plan_with_the_default_formats_loads_no_plotting_library(tmp_path):
    from pathlib import Path

    scene = Path(__file__).resolve().parent.parent / "missions" / "paper-case-1.yaml"
    loaded = modules_loaded_by(
        f"from mavplan.cli import main; assert main(['plan', {str(scene)!r}, '-o', {str(tmp_path)!r}]) == 0"
    )
    assert "mavplan.pipeline" in loaded
    assert not {m for m in loaded if m.split(".")[0] in PLOTTING}


def test_link_and_sim_do_not_import_each_other():
    """The ground station and the simulated vehicle meet only on the wire (and in the CLI)."""
    assert not {m for m in modules_loaded_by("import mavplan.sim") if m.startswith("mavplan.link")}
    assert not {m for m in modules_loaded_by("import mavplan.link") if m.startswith("mavplan.sim")}


def _layer_violations(layers: list[list[str]]) -> list[tuple[str, str]]:
    """Imports (lazy ones too) from a module to one of a later layer: ``layers`` lists the
    modules from the bottom up, a layer being modules that may import one another's layers
    below only."""
    graph = _module_graph()
    rank = {m: k for k, layer in enumerate(layers) for m in layer}
    return sorted(
        (m, w)
        for m in rank
        for w in graph[m]
        if w in rank and rank[w] >= rank[m] and w != m
    )


def test_the_pipeline_steps_import_only_the_steps_before_them():
    """route and rtl (the scenario as a flight) <- plan <- mission <- check <- job; the package
    ``__init__`` only re-exports."""
    p = "mavplan.pipeline."
    layers = [[p + "route", p + "rtl"], [p + "plan"], [p + "mission"], [p + "check"], [p + "job"]]
    assert _layer_violations(layers) == []
    assert not {
        m
        for m in _module_graph()["mavplan.pipeline.route"] | _module_graph()["mavplan.pipeline.plan"]
        if m.startswith(("mavplan.cli", "mavplan.link", "mavplan.sim", "mavplan.views", "mavplan.outputs"))
    }


def test_each_cli_command_module_imports_only_the_shared_cli_module():
    """plan, show, upload, download, sim and batch know nothing of each other; the parser
    knows them all, and ``main`` (app) the parser."""
    c = "mavplan.cli."
    commands = [c + name for name in ("plan", "show", "upload", "download", "sim", "batch")]
    graph = _module_graph()
    for command in commands:
        assert {m for m in graph[command] if m.startswith("mavplan.cli")} <= {c + "common"}
    assert _layer_violations([[c + "common"], commands, [c + "parser"], [c + "app"]]) == []


def test_the_link_client_parts_are_layered_and_the_parameter_part_knows_no_mission_transfer():
    """session <- preflight, param_client <- mission_client <- client (VehicleLink): the
    parameter protocol can grow in param_client without touching the mission transfer."""
    k = "mavplan.link."
    layers = [
        [k + "reports"],
        [k + "session"],
        [k + "preflight", k + "param_client"],
        [k + "mission_client"],
        [k + "client"],
    ]
    assert _layer_violations(layers) == []
    assert k + "mission_client" not in _module_graph()[k + "param_client"]


def test_the_layer_checker_finds_an_upward_import():
    assert _layer_violations([["mavplan.pipeline.job"], ["mavplan.pipeline.plan"]]) == [
        ("mavplan.pipeline.job", "mavplan.pipeline.plan")
    ]


#: Comparisons with an autopilot's name outside the dialects still tolerated, each with the
#: issue that removes it: (module, function).
KNOWN_AUTOPILOT_BRANCHES = {
    # The return-to-launch rule (what each autopilot flies on RTL): the failsafe-return issue
    # moves the return model into the dialects.
    ("mavplan.pipeline.rtl", "rtl_path_m"),
}


def _autopilot_name_uses(tree, names: set[str]):
    """(function, line, what) of each comparison with, and each dict key that is, one of
    ``names`` as a string literal (``autopilot == "px4"``, ``name in ("px4", ...)``,
    ``{"px4": ...}``)."""
    import ast

    def literal_names(node) -> set[str]:
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            return {node.value} & names
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            return set().union(*(literal_names(e) for e in node.elts)) if node.elts else set()
        return set()

    found = []

    def visit(node, function: str) -> None:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            function = node.name
        if isinstance(node, ast.Compare):
            hit = set().union(*(literal_names(n) for n in [node.left, *node.comparators]))
            if hit:
                found.append((function, node.lineno, f"compares with {sorted(hit)}"))
        elif isinstance(node, ast.Dict):
            hit = set().union(*(literal_names(k) for k in node.keys if k is not None))
            if hit:
                found.append((function, node.lineno, f"a table keyed by {sorted(hit)}"))
        for child in ast.iter_child_nodes(node):
            visit(child, function)

    visit(tree, "<module>")
    return found


def test_no_code_outside_the_dialects_compares_an_autopilot_name_or_keys_a_table_by_one():
    """Every autopilot-specific answer is the dialect's (``docs/design.md``, "Dialects"):
    adding an autopilot is one dialect module and one registry entry."""
    import ast

    from mavplan.dialects import BY_NAME

    names = set(BY_NAME)
    root = Path(__file__).resolve().parent.parent / "mavplan"
    offences = []
    for path in sorted(root.rglob("*.py")):
        module = ".".join(path.relative_to(root.parent).with_suffix("").parts)
        if module.startswith("mavplan.dialects"):
            continue
        for function, line, what in _autopilot_name_uses(ast.parse(path.read_text()), names):
            if (module, function) not in KNOWN_AUTOPILOT_BRANCHES:
                offences.append(f"{module}:{line} ({function}) {what}")
    assert offences == []


def test_the_autopilot_name_finder_sees_comparisons_and_table_keys():
    import ast

    code = (
        "def f(a, d):\n"
        "    if a.autopilot == 'px4': pass\n"
        "    if d.name in ('ardupilot', 'x'): pass\n"
        "    return {'px4': 1}, a == 'quad'\n"
    )
    found = _autopilot_name_uses(ast.parse(code), {"px4", "ardupilot"})
    assert [(f, line) for f, line, _ in found] == [("f", 2), ("f", 3), ("f", 4)]


#: The layers of ``docs/design.md``, from the bottom up: a module imports (lazily or not)
#: only modules of its own package or of a layer below its own.
LAYERS: list[list[str]] = [
    # mission.requirements is a value type (VehicleRequirement) with no mavplan imports: the
    # dialects say which requirements a feature has, so it sits below them, at the bottom.
    ["mavplan.mission.requirements"],
    [
        "mavplan.errors",
        "mavplan.validation",
        "mavplan.geodesy",
        "mavplan.atomic",
        "mavplan.inputs",
        "mavplan.dialects",
    ],
    ["mavplan.extras"],
    ["mavplan.geometry"],
    ["mavplan.planning"],
    ["mavplan.vehicles"],
    ["mavplan.scenario"],
    ["mavplan.mission"],
    # the failsafe returns: arrays, a World and a dialect's return model (issue 20)
    ["mavplan.failsafe"],
    ["mavplan.link", "mavplan.sim"],
    ["mavplan.pipeline"],
    ["mavplan.estimate"],
    ["mavplan.summary", "mavplan.views"],
    ["mavplan.outputs"],
    ["mavplan.batch"],
    ["mavplan.cli", "mavplan.aio"],
]

#: Upward imports allowed, each with its reason (the next architecture step removes them).
ALLOWED_UPWARD = {
    # plan_mission refuses a mission past the usable battery, as the CLI does (the API is
    # safe by default); the estimate models the flight with the pipeline's route helpers
    # (landing surface, local frame), so it sits above the pipeline. Moving those helpers
    # down into the scenario package would let the estimate sit below.
    "mavplan.pipeline.job -> mavplan.estimate",
}


def _layer_of(module: str) -> tuple[int, str] | None:
    for k, layer in enumerate(LAYERS):
        for package in layer:
            if module == package or module.startswith(package + "."):
                return k, package
    return None


def test_every_module_is_in_a_layer():
    unplaced = sorted(m for m in _module_graph() if m != "mavplan" and _layer_of(m) is None)
    assert unplaced == [], "add them to LAYERS (and to docs/design.md)"


def test_imports_point_down_the_layers_lazy_ones_too():
    upward = []
    for module, imported in _module_graph().items():
        here = _layer_of(module)
        for other in imported:
            there = _layer_of(other)
            if here is None or there is None or there[1] == here[1]:
                continue
            if there[0] >= here[0]:
                upward.append(f"{module} -> {other}")
    assert sorted(set(upward) - ALLOWED_UPWARD) == []
