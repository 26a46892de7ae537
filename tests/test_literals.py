"""One definition per fact: the lane width, a car's size, a CAV's command limits and the decision rate are defined
once (``world.dimensions``; the shield's assumptions in ``configs/shield.yaml``); a default, constant or field
named for one of them that holds a number again elsewhere is a second definition that can go stale (a scenario
at 10 Hz with gains designed for 15, a kernel with its own brake limit).  And the shield is passed, never a
default argument (a run's ``--shield`` must reach every function that judges safety)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("world", "agents", "bench", "dashboards")
FACTS = {"lane_width", "lane_w", "frequency", "freq", "dt", "tau", "response_mate", "cav_brake_max", "brake_max",
         "acc_max", "length", "width", "vehicle_length", "vehicle_width", "observer_length", "default_frequency",
         "cav_acc_max"}
DEFINITIONS = {"world/dimensions.py"}  # where each is defined
ALLOWED = {  # (file, name): a number that is another fact under the same name, reviewed
    ("world/scenario_config.py", "length"),  # the road's length [m], a scenario parameter
    ("agents/tricod/fsm.py", "length"),
    ("world/levelk.py", "acc_max"),  # highway-env's IDMVehicle.ACC_MAX in the compiled module itself (numba's cache
    # follows the file); tests/world/test_dimensions.py checks it against highway-env
}


def _is_number(node) -> bool:
    if isinstance(node, ast.Constant):
        return isinstance(node.value, (int, float)) and not isinstance(node.value, bool)
    if isinstance(node, ast.UnaryOp):
        return _is_number(node.operand)
    if isinstance(node, ast.BinOp):
        return _is_number(node.left) and _is_number(node.right)
    if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "field":
        return any(k.arg == "default" and _is_number(k.value) for k in node.keywords)
    return False


def _fact(name: str | None) -> bool:
    return name is not None and name.lower() in FACTS


def numbers_for_facts(root: Path = ROOT) -> list[str]:
    out = []
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            rel = f.relative_to(root).as_posix()
            if rel in DEFINITIONS:
                continue
            for node in ast.walk(ast.parse(f.read_text())):
                hits = []
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    a = node.args
                    pos = a.posonlyargs + a.args
                    hits += [(p.arg, d) for p, d in zip(pos[len(pos) - len(a.defaults):], a.defaults)]
                    hits += [(p.arg, d) for p, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None]
                elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value is not None:
                    hits.append((node.target.id, node.value))
                elif isinstance(node, ast.Assign):
                    hits += [(t.id, node.value) for t in node.targets if isinstance(t, ast.Name)]
                elif isinstance(node, ast.Call) and getattr(node.func, "id", None) == "getattr" and len(node.args) == 3 \
                        and isinstance(node.args[1], ast.Constant):
                    hits.append((str(node.args[1].value), node.args[2]))
                for name, value in hits:
                    if _fact(name) and _is_number(value) and (rel, name.lower()) not in ALLOWED:
                        out.append((value.lineno, f"{rel}:{value.lineno}: {name} = {ast.unparse(value)}"))
    return [text for _, text in sorted(out, key=lambda t: (t[1].split(":")[0], t[0]))]


def test_each_fact_is_defined_once():
    found = numbers_for_facts()
    assert not found, "a second definition of a fact of world.dimensions (use it instead): " + "; ".join(found)


def test_the_check_finds_a_second_definition(tmp_path):
    (tmp_path / "world").mkdir()
    (tmp_path / "world" / "m.py").write_text("def f(lane_width: float = 4.0, dt=1 / 15):\n    return getattr(f, "
                                             "'frequency', 15)\nLENGTH = 5.0\n")
    for pkg in PACKAGES[1:]:
        (tmp_path / pkg).mkdir()
    assert numbers_for_facts(tmp_path) == ["world/m.py:1: lane_width = 4.0", "world/m.py:1: dt = 1 / 15",
                                           "world/m.py:2: frequency = 15", "world/m.py:3: LENGTH = 5.0"]


def shield_defaults(root: Path = ROOT) -> list[str]:
    """Functions whose shield is a default argument: a run's ``--shield`` would not reach them."""
    out = []
    for pkg in PACKAGES:
        for f in sorted((root / pkg).rglob("*.py")):
            for node in ast.walk(ast.parse(f.read_text())):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    for d in node.args.defaults + [d for d in node.args.kw_defaults if d is not None]:
                        if "SHIELD" in ast.unparse(d):
                            out.append(f"{f.relative_to(root).as_posix()}:{d.lineno}: {node.name}(... = "
                                       f"{ast.unparse(d)})")
    return out


def test_the_shield_is_passed_never_defaulted(tmp_path):
    assert not shield_defaults(), "pass the shield explicitly: " + "; ".join(shield_defaults())
    for pkg in PACKAGES:
        (tmp_path / pkg).mkdir()
    (tmp_path / "agents" / "m.py").write_text("def f(scene, shield=DEFAULT_SHIELD):\n    pass\n"
                                              "def g(scene, *, shield=S.DEFAULT_SHIELD):\n    pass\n")
    assert shield_defaults(tmp_path) == ["agents/m.py:1: f(... = DEFAULT_SHIELD)",
                                         "agents/m.py:3: g(... = S.DEFAULT_SHIELD)"]
