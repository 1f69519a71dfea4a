"""ROS 2 node heeltoe_planner (placeholder life cycle; the logic lands with its issue)."""

from __future__ import annotations

from rclpy.node import Node

from heeltoe_msgs_py.base_node import main_wrapper
from heeltoe_msgs_py.contract import NODE_PLANNER


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_PLANNER)


def main() -> None:
    main_wrapper(PlannerNode)


if __name__ == "__main__":
    main()
