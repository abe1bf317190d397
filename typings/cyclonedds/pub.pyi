from typing import Generic, TypeVar

from cyclonedds.core import Entity, Listener
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.qos import Qos
from cyclonedds.topic import Topic

_T = TypeVar("_T", bound=IdlStruct)

class DataWriter(Entity, Generic[_T]):
    def __init__(
        self,
        publisher_or_participant: DomainParticipant,
        topic: Topic[_T],
        qos: Qos | None = None,
        listener: Listener | None = None,
    ) -> None: ...
    def write(self, sample: _T, timestamp: int | None = None) -> None: ...
    def get_matched_subscriptions(self) -> list[int]: ...
