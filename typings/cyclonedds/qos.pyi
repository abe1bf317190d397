from typing import ClassVar

class BasePolicy: ...

class Policy:
    class Reliability:
        BestEffort: ClassVar[BasePolicy]
        class Reliable(BasePolicy):
            def __init__(self, max_blocking_time: int) -> None: ...

    class Durability:
        Volatile: ClassVar[BasePolicy]
        TransientLocal: ClassVar[BasePolicy]

    class History:
        class KeepLast(BasePolicy):
            def __init__(self, depth: int) -> None: ...

class Qos:
    def __init__(self, *policies: BasePolicy, base: Qos | None = None) -> None: ...
