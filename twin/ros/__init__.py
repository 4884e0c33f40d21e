"""ROS interop: record missions as ROS 2 bags (MCAP) and replay bags through the localizer.

Reading and writing use ``rosbags`` (pure Python, reads ROS 1 and ROS 2 bags, writes ROS 2 MCAP);
it is an optional extra (``pip install -e '.[ros]'``). Conventions (frames, topics, units) are in
:mod:`twin.ros.conventions` and the README.
"""
