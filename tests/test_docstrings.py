"""
Meta-tests of the docstrings (HOUSE.md): SB3's ``:param x:`` style, every constructor and function argument
documented, no documented argument that does not exist, and every algorithm's docstring opening with its full
name followed by ``Paper:`` and ``Original implementation:`` lines.

Each test collects every problem first and asserts on the whole list, so one run reports all of them.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from collections.abc import Callable, Iterator
from types import ModuleType

from stable_baselines3.common.base_class import BaseAlgorithm

import sb3_robust

PARAM = re.compile(r":param\s+(?:[^:\s]+\s+)?(\w+)\s*:")


def _modules() -> list[ModuleType]:
    modules = [sb3_robust]
    for info in pkgutil.walk_packages(sb3_robust.__path__, prefix="sb3_robust."):
        modules.append(importlib.import_module(info.name))
    return modules


MODULES = _modules()


def _public_classes() -> dict[str, type]:
    """Classes defined in sb3_robust (not re-exported ones) with a public name, plus every class in an ``__all__``."""
    classes: dict[str, type] = {}
    for module in MODULES:
        names = set(getattr(module, "__all__", ())) | {name for name in vars(module) if not name.startswith("_")}
        for name in sorted(names):
            obj = getattr(module, name, None)
            if inspect.isclass(obj) and obj.__module__.startswith("sb3_robust"):
                classes[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return classes


def _public_functions() -> dict[str, Callable]:
    """Module-level public functions defined in sb3_robust."""
    functions: dict[str, Callable] = {}
    for module in MODULES:
        for name, obj in vars(module).items():
            if not name.startswith("_") and inspect.isfunction(obj) and obj.__module__ == module.__name__:
                functions[f"{module.__name__}.{name}"] = obj
    return functions


def _public_methods(classes: dict[str, type]) -> Iterator[tuple[str, Callable]]:
    """Public methods (and static/class methods) defined in the body of an sb3_robust class."""
    for qualname, cls in classes.items():
        if _is_protocol(cls):
            continue  # a typing stub, documented by its class docstring
        for name, member in vars(cls).items():
            if name.startswith("_"):
                continue
            function = member.__func__ if isinstance(member, (staticmethod, classmethod)) else member
            if inspect.isfunction(function):
                yield f"{qualname}.{name}", function


def _is_protocol(cls: type) -> bool:
    return bool(getattr(cls, "_is_protocol", False))


def _arguments(function: Callable) -> list[str]:
    """Named arguments of ``function``, without ``self``/``cls``, ``*args`` and ``**kwargs``."""
    parameters = list(inspect.signature(function).parameters.values())
    if parameters and parameters[0].name in ("self", "cls"):
        parameters = parameters[1:]
    return [p.name for p in parameters if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]


def _all_arguments(function: Callable) -> set[str]:
    """Every argument name, ``*args``/``**kwargs`` included (those may be documented, e.g. ``:param kwargs:``)."""
    return set(inspect.signature(function).parameters) - {"self", "cls"}


def _documented(*docstrings: str | None) -> list[str]:
    return [name for doc in docstrings if doc for name in PARAM.findall(doc)]


def _report(*sections: tuple[str, list[str]]) -> str:
    """All the problems, one per line, under their headings (pytest would truncate the lists)."""
    return "\n".join(f"{title}:\n  " + "\n  ".join(items) for title, items in sections if items)


CLASSES = _public_classes()
FUNCTIONS = _public_functions()


def test_the_expected_classes_are_checked():
    """The collection really sees the public classes (a guard against the meta-test silently checking nothing)."""
    from sb3_robust.ar_ddpg.policies import ActionRobustPolicy, CnnPolicy, MultiInputPolicy
    from sb3_robust.envs.double_integrator import DoubleIntegratorEnv
    from sb3_robust.wrappers import ActionPerturbationWrapper, MassShiftWrapper, ParameterRandomizationWrapper

    expected = {
        sb3_robust.ActionRobustDDPG,
        ActionRobustPolicy,
        CnnPolicy,
        MultiInputPolicy,
        DoubleIntegratorEnv,
        ActionPerturbationWrapper,
        MassShiftWrapper,
        ParameterRandomizationWrapper,
    }
    assert expected <= set(CLASSES.values())
    assert "sb3_robust.evaluation.grid.evaluate_robustness" in FUNCTIONS
    assert "sb3_robust.evaluation.report.write_report" in FUNCTIONS


def test_every_constructor_argument_is_documented():
    missing, stale, no_docstring = [], [], []
    for qualname, cls in CLASSES.items():
        if not cls.__doc__ or not cls.__doc__.strip():
            no_docstring.append(qualname)
        if "__init__" not in vars(cls) or _is_protocol(cls):
            continue  # the inherited constructor is checked (and documented) where it is defined
        init = vars(cls)["__init__"]
        documented = _documented(cls.__doc__, init.__doc__)
        # Private arguments too: SB3 documents ``:param _init_setup_model:``
        missing += [f"{qualname}: {name}" for name in _arguments(init) if name not in documented]
        stale += [f"{qualname}: {name}" for name in documented if name not in _all_arguments(init)]
    assert (no_docstring, missing, stale) == ([], [], []), _report(
        ("classes without a docstring", no_docstring),
        ("constructor arguments without a `:param NAME:`", missing),
        ("`:param NAME:` for arguments the constructor does not have", stale),
    )


def test_every_public_function_argument_is_documented():
    """Module-level functions (sb3_robust.evaluation first of all) and public methods of our classes."""
    missing, stale, no_docstring = [], [], []
    methods = dict(_public_methods(CLASSES))
    for qualname, function in [*FUNCTIONS.items(), *methods.items()]:
        if not function.__doc__ or not function.__doc__.strip():
            # A method overriding a documented base method inherits its documentation (Sphinx does the same)
            if qualname in methods and _inherits_doc(qualname, function):
                continue
            no_docstring.append(qualname)
            continue
        documented = _documented(function.__doc__)
        missing += [f"{qualname}: {name}" for name in _arguments(function) if name not in documented]
        stale += [f"{qualname}: {name}" for name in documented if name not in _all_arguments(function)]
    assert (no_docstring, missing, stale) == ([], [], []), _report(
        ("public functions without a docstring", no_docstring),
        ("arguments without a `:param NAME:`", missing),
        ("`:param NAME:` for arguments the function does not have", stale),
    )


def _inherits_doc(qualname: str, function: Callable) -> bool:
    class_qualname, name = qualname.rsplit(".", 1)
    cls = CLASSES.get(class_qualname)
    if cls is None:
        return False
    return any(getattr(getattr(base, name, None), "__doc__", None) for base in cls.__mro__[1:])


def test_evaluation_functions_are_documented():
    """Every public function of sb3_robust.evaluation documents all its arguments and its return value."""
    import sb3_robust.evaluation

    problems = []
    for name in sb3_robust.evaluation.__all__:
        function = getattr(sb3_robust.evaluation, name)
        if not inspect.isfunction(function):
            continue
        doc = function.__doc__ or ""
        documented = _documented(doc)
        problems += [f"{name}: {arg}" for arg in _arguments(function) if arg not in documented]
        if ":return:" not in doc:
            problems.append(f"{name}: no :return:")
    assert problems == [], _report(("sb3_robust.evaluation", problems))


def _algorithms() -> dict[str, type[BaseAlgorithm]]:
    import sb3_robust
    from sb3_robust.zoo import ALGOS

    # the public algorithms (base classes such as EnsembleTD3 are not algorithms of a paper)
    public = set(sb3_robust.__all__)
    algorithms = {
        cls.__qualname__: cls for cls in CLASSES.values() if issubclass(cls, BaseAlgorithm) and cls.__qualname__ in public
    }
    algorithms.update({cls.__qualname__: cls for cls in ALGOS.values()})
    return algorithms


def test_algorithm_docstrings_open_with_name_paper_and_implementation():
    algorithms = _algorithms()
    assert "ActionRobustDDPG" in algorithms
    problems = []
    for name, cls in algorithms.items():
        lines = [line.strip() for line in inspect.cleandoc(cls.__doc__ or "").splitlines()]
        first = lines[0] if lines else ""
        # "Twin Delayed DDPG (TD3)" style: a full name of several words, then the abbreviation in parentheses
        if not re.match(r"^[A-Z][\w\-]*(?:[ \-][\w\-]+)+ \([\w\-]+\)", first):
            problems.append(f"{name}: first line does not open with 'Full Name (ABBREVIATION)': {first!r}")
        if not any(line.startswith("Paper:") and len(line) > len("Paper:") for line in lines):
            problems.append(f"{name}: no 'Paper:' line")
        if not any(line.startswith("Original implementation:") for line in lines):
            problems.append(f"{name}: no 'Original implementation:' line")
        # The order of SB3's docstrings: name, then Paper, then Original implementation, then the parameters
        order = [
            next((i for i, line in enumerate(lines) if line.startswith(prefix)), None)
            for prefix in ("Paper:", "Original implementation:", ":param")
        ]
        if None not in order and order != sorted(order):
            problems.append(f"{name}: expected name, 'Paper:', 'Original implementation:', then ':param' lines")
    assert problems == [], _report(("algorithm docstrings", problems))
