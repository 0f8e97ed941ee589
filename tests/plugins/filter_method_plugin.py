"""A user's plugin: one new filter method, registered from outside the package.

``cbf-zone-nobackup`` is the full method without its backup: the CBF-QP in the buffer zones,
blended by the zone weight, and no stuck test (so no backup MPC is built or run). Loaded
by ``zcbf-gym ... --plugin plugins.filter_method_plugin`` (``tests/`` is on the path).
"""

from zcbf_gym.control.methods import FilterMethod, register_filter_method

NAME = "cbf-zone-nobackup"

METHOD = register_filter_method(FilterMethod(NAME, "CBF-Zone (no backup)"))
