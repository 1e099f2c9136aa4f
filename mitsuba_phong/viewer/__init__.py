"""``mitsuba-phong view``: a live viewer in the browser (:mod:`.server`, the
web server and its protocol; :mod:`.session`, the scene, its controls,
frames and saving; ``static/``, the page). Needs aiohttp (the ``view``
extra)."""
