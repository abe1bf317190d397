from typing import Generic, TypeVar

from cyclonedds.core import Entity, Listener
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.qos import Qos
from cyclonedds.topic import Topic

_T = TypeVar("_T", bound=IdlStruct)

class DataReader(Entity, Generic[_T]):
    def __init__(
        self,
        subscriber_or_participant: DomainParticipant,
        topic: Topic[_T],
        qos: Qos | None = None,
        listener: Listener | None = None,
    ) -> None: ...
    def take(
        self, N: int = 1, condition: Entity | None = None, instance_handle: int | None = None
    ) -> list[_T]: ...
