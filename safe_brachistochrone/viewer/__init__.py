"""3-D replays in the browser: a result as one self-contained HTML page (Meshcat).

:class:`Replay` is what a page shows (saved and loaded as ``.npz``);
:func:`closed_loop_replay`, :func:`table1_replay` and :func:`solution_replay`
make one from a closed-loop run, a Table I collision or a safe-brachistochrone
optimum; :func:`write_replay` writes the page. Writing needs the optional
extra ``viewer`` (``pip install 'safe-coexistence[viewer]'``, which brings
``meshcat``); the page itself needs only a browser, offline.
"""

from safe_brachistochrone.viewer.html import replay_html, write_replay
from safe_brachistochrone.viewer.replay import Replay
from safe_brachistochrone.viewer.sources import closed_loop_replay, solution_replay, table1_replay

__all__ = [
    "Replay",
    "closed_loop_replay",
    "replay_html",
    "solution_replay",
    "table1_replay",
    "write_replay",
]
