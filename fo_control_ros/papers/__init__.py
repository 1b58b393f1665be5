"""The source papers' numerical examples, each run with the project's own components.

Every example module defines TITLE (str) and run(output_dir=None) -> PaperResult
(fo_control_ros.papers.base). Modules are imported only when an example is run.
"""
import importlib

EXAMPLES = {
    '000-sec4': 'fo_control_ros.papers.p000_sec4',
    '001-ex1': 'fo_control_ros.papers.p001_ex1',
    '002-ex1': 'fo_control_ros.papers.p002_ex1',
    '003-ex1': 'fo_control_ros.papers.p003_ex1',
}


def available() -> dict:
    """name -> module for the examples whose module is present."""
    out = {}
    for name, mod in EXAMPLES.items():
        try:
            out[name] = importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise
    return out


def load(name: str):
    if name not in EXAMPLES:
        raise ValueError(f'unknown paper example {name!r}; known: {", ".join(EXAMPLES)}')
    mods = available()
    if name not in mods:
        raise ValueError(f'paper example {name!r} is not built in this version')
    return mods[name]
