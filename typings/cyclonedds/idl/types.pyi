from typing import Annotated

int32 = Annotated[int, "int32"]
uint8 = Annotated[int, "uint8"]
uint32 = Annotated[int, "uint32"]

class sequence:
    def __init__(self, subtype: object, max_length: int | None = None) -> None: ...
