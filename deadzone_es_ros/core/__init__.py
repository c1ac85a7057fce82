"""The pure core: no rclpy, no YAML, no files.

:mod:`.parameters` (the parameter table) and :mod:`.topology` (the topic table) are the two
tables every other layer reads; :mod:`.config` builds the typed configuration from a flat
parameter map; :mod:`.loop` makes the step objects (:mod:`.plant`, :mod:`.lqg`,
:mod:`.extremum_seeker` with its :mod:`.estimators`) that both :mod:`.simulation` and the
nodes step; :mod:`.models` holds the model registry.
"""
