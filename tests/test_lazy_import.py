"""`import retrocost` is light; public names and subpackages load on first use."""

import subprocess
import sys

import pytest


def _run(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_import_loads_neither_numba_nor_matplotlib():
    _run("import retrocost, sys; "
         "assert 'numba' not in sys.modules and 'matplotlib' not in sys.modules, "
         "sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'matplotlib'))")


def test_import_loads_no_numeric_stack_beyond_numpy():
    out = _run("import retrocost, sys; "
               "print(' '.join(m for m in ('control', 'scipy', 'numba', 'matplotlib') "
               "if m in sys.modules))")
    assert out.strip() == ""


@pytest.mark.parametrize("first", ["import retrocost.batch",
                                   "import retrocost.simulate",
                                   "from retrocost.simulate import simulate",
                                   "import retrocost.experiments"])
def test_simulate_stays_the_function_after_its_module_is_imported(first):
    _run(f"{first}\nimport retrocost as rc\n"
         "assert callable(rc.simulate) and rc.simulate.__module__ == 'retrocost.simulate'\n"
         "from retrocost import simulate\nassert simulate is rc.simulate")


def test_public_names_subpackages_and_dir():
    _run("import retrocost as rc\n"
         "assert set(rc.__all__) <= set(dir(rc))\n"
         "assert rc.RCAC.__name__ == 'RCAC' and rc.core.__name__ == 'retrocost.core'\n"
         "assert rc.systems.mp_siso().nstates == 2\n"
         "assert callable(rc.methods.identification.close_subsystem_loop)\n"
         "assert rc.methods.estimation.fir_inverse.__name__.endswith('fir_inverse')\n"
         "from retrocost import RCAC, simulate_batch, InputReconstructor\n"
         "ns = {}\nexec('from retrocost import *', ns)\n"
         "assert set(rc.__all__) <= set(ns)\n"
         "try:\n    rc.no_such_name\nexcept AttributeError:\n    pass\n"
         "else:\n    raise SystemExit('no AttributeError')\n"
         "assert not hasattr(rc, 'no_such_name')")


def test_plotting_imports_matplotlib_only_when_a_figure_is_made():
    _run("import sys, retrocost.plotting as p\n"
         "assert 'matplotlib' not in sys.modules\n"
         "fig, ax = p.new_figure()\n"
         "assert 'matplotlib' in sys.modules and 'matplotlib.pyplot' not in sys.modules")
