"""A lab's own dVRK recordings (ROS 1 .bag, ROS 2 .db3 and .mcap) -> a LeRobot dataset with the
converted release's features (`lerobot-dvrk convert-bags`, docs/bags.md).

The data flow: which bags a folder holds (`discover`) -> which topic feeds which stream (`topic_map`)
-> every bag's topics, and the streams the dataset records (`survey`) -> each bag read and checked in
full (`bag_reader`, `message_kinds`, `streams`, `images`) -> its frame grid and held samples
(`timeline`) -> its vectors (`vectors`, `features`) and its cameras' frame recipes (`frames`), as the
dataset writer's `EpisodeSource` (`inspection`) -> the dataset, its record and card (`convert`, `card`);
`distributed` runs the per-bag job under datatrove. Only this package imports rosbags.
"""
