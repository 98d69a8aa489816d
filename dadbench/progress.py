"""Progress reporting without printing below the CLI.

Library code receives an optional ``progress`` object and calls
``bar = progress.task(label, total)``, ``bar.advance(**postfix)``, ``bar.close()``.
The CLI passes :class:`TqdmProgress` (bars on stderr); everything else passes ``None``.
"""

from __future__ import annotations

import sys

from tqdm.auto import tqdm


class _Bar:
    def __init__(self, label, total, **kw):
        self._bar = tqdm(total=total, desc=label, file=sys.stderr, leave=False,
                         dynamic_ncols=True, **kw)

    def advance(self, n: int = 1, **postfix):
        if postfix:
            self._bar.set_postfix(postfix, refresh=False)
        self._bar.update(n)

    def close(self):
        self._bar.close()


class TqdmProgress:
    """Progress bars on stderr (disabled when ``enabled`` is false).

    Parameters
    ----------
    enabled : bool
        Show the bars.
    """

    def __init__(self, enabled: bool = True):
        self.enabled = enabled

    def task(self, label: str, total: int | None = None):
        """A progress bar for one piece of work.

        Parameters
        ----------
        label : str
            The bar's label.
        total : int or None
            Steps in all (``None``: unknown).

        Returns
        -------
        object
            With ``advance(**postfix)`` and ``close()``.
        """
        return _Bar(label, total, disable=not self.enabled)

    def message(self, text: str):
        """Print ``text`` above the bars (nothing when disabled).

        Parameters
        ----------
        text : str
            The line.
        """
        if self.enabled:
                tqdm.write(text, file=sys.stderr)
