"""The mjassist dm_control task suite (shipped inside the package as ``mjassist.tasks``).

The ``planar_grasp`` domain and its loader land with the task-suite issue; this package is
where they live, so that ``import mjassist.tasks`` already works from an installed wheel.
"""
