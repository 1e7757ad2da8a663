"""Every call whose form depends on the installed Rerun release, in one place.

neurospike supports the Rerun releases from :data:`RERUN_OLDEST` to :data:`RERUN_NEWEST`
(``pyproject.toml`` pins the same range; CI renders a recording made by each end in that
release's own headless viewer). The form is chosen by what the installed SDK offers, not by
parsing its version, so that a release in between works when it offers either form.

What changed between the two ends, for the parts neurospike uses:

* the viewer's control client: ``rerun.experimental.ViewerClient`` up to 0.46, ``rerun.Viewer``
  from 0.47 on (the old name warns that it is deprecated): :func:`viewer_client`;
* the time panel's play state left the blueprint in 0.45 (``TimePanel(play_state=...)`` is
  refused). The default layout sets none, on every release; the plots open on the whole run by their
  own view range instead (see :func:`~neurospike.viz.rerun_layout.default_blueprint`).

Calls that both ends share are made directly, e.g. ``rerun.escape_entity_path_part`` (the entity path
of a named state, :func:`~neurospike.viz.rerun_layout.entity_parts`), which 0.41 and 0.47 both offer
and escape alike.
"""

from __future__ import annotations

from typing import Any

__all__ = ["RERUN_OLDEST", "RERUN_NEWEST", "viewer_client"]

# The oldest release kept: the one the layout was written and first tested against (nothing older
# is tested, so nothing older is claimed); its recordings open in the newest viewer too.
RERUN_OLDEST = "0.41.0"
# The newest release tested: the current one when the range was last widened.
RERUN_NEWEST = "0.47.0"


def viewer_client(url: str) -> Any:
    """A client of the viewer (or server) at ``url`` (``rerun+http://HOST:PORT/proxy``) that opens files,
    reports what is loaded and takes screenshots: ``rerun.Viewer`` where it exists, else
    ``rerun.experimental.ViewerClient``."""
    import rerun as rr

    viewer = getattr(rr, "Viewer", None)
    if viewer is not None:
        return viewer.connect(url)
    from rerun.experimental import ViewerClient

    return ViewerClient.connect(url)
