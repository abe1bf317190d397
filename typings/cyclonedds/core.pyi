from typing import Any

class DDSException(Exception):
    code: int
    msg: str
    def __init__(self, code: int, msg: str | None = None, **kwargs: Any) -> None: ...

class DDS:
    def __init__(self, reference: int) -> None: ...

class Entity(DDS):
    def __init__(self, ref: int, listener: Listener | None = None) -> None: ...

class Listener(DDS):
    def __init__(self, **kwargs: Any) -> None: ...
