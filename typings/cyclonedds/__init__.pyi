# Type stubs for the part of Eclipse Cyclone DDS's Python binding (cyclonedds, the [ros2] extra)
# that supervisor/ros2/ uses, mirroring cyclonedds 11's own annotations. With them, `mypy --strict`
# judges supervisor/ros2/ the same whether the extra is installed or not (mypy_path in
# pyproject.toml: these stubs win over the installed package). Extend them when ros2/ uses more.
