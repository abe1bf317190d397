from typing import Any

class IdlMeta(type):
    def __new__(
        metacls, name: str, bases: tuple[type, ...], namespace: dict[str, Any], **kwds: Any
    ) -> IdlMeta: ...

class IdlStruct(metaclass=IdlMeta):
    # the metaclass takes the class keywords (typename, keylist, ...)
    def __init_subclass__(cls, **kwargs: Any) -> None: ...
