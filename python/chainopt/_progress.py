"""Progress bars through tqdm: ``tqdm.auto`` (a widget in Jupyter, text on a terminal) where
ipywidgets is installed, tqdm's text bar otherwise (``tqdm.auto`` would warn in a notebook
without ipywidgets before falling back to it)."""

from __future__ import annotations

import importlib.util
import sys


def in_kernel() -> bool:
    """True when this code runs in a Jupyter kernel (IPython's shell has a kernel), not merely
    when a module imported ipykernel."""
    ip = sys.modules.get("IPython")
    if ip is None:
        return False
    try:
        shell = ip.get_ipython()
    except Exception:  # noqa: BLE001 - an IPython without a usable shell: no kernel
        return False
    return shell is not None and getattr(shell, "kernel", None) is not None


def interactive() -> bool:
    """True on a terminal or in a Jupyter kernel: where a bar shown by default is seen."""
    return sys.stderr.isatty() or in_kernel()


def tqdm_class():
    """The tqdm class to use."""
    if in_kernel() and importlib.util.find_spec("ipywidgets") is not None:
        from tqdm.auto import tqdm
    else:
        from tqdm import tqdm
    return tqdm


class Bar:
    """A tqdm bar set to absolute counts: ``bar(done)`` (or ``bar(done, best)`` with a
    postfix of the best value in W); disabled bars do nothing."""

    def __init__(self, total: int, desc: str, enabled: bool, unit: str = "eval"):
        self.enabled = bool(enabled)
        self.total = int(total)
        self._bar = (tqdm_class()(total=self.total, desc=desc, unit=unit, leave=True,
                                  dynamic_ncols=True, mininterval=0.5)
                     if self.enabled else None)

    def __call__(self, done, best=None, *_):
        if self._bar is None:
            return False
        if best is not None:
            self._bar.set_postfix_str(f"best {best:.2f} W", refresh=False)
        self._bar.update(min(int(done), self.total) - self._bar.n)
        return False

    def close(self):
        if self._bar is not None:
            self._bar.close()
            self._bar = None
