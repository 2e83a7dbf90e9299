"""The bag tools behind the ``process_bag`` and ``record_sim`` commands (their command lines:
:mod:`sins_ukf_ros.process_bag`, :mod:`sins_ukf_ros.record_sim`), through ``rosbags``, no ROS needed:

- :mod:`.io`: reading ROS 1 / ROS 2 bags, writing ROS 2 bags;
- :mod:`.source`: a bag as the replay node's data source;
- :mod:`.setup`: what ``process_bag`` reads from the estimator node's parameter file;
- :mod:`.process`: ``process()``, a bag through the estimator into an output bag, CSV and plots;
- :mod:`.pipeline`: stepping the filter over the readings, in this process or in a second one;
- :mod:`.truth`: the truth topic, interpolated and compared with the estimate;
- :mod:`.report`: the run's summary text and the CSV rows;
- :mod:`.plots`: the matplotlib figures;
- :mod:`.record`: ``record()``, the replay node's simulated stream into a bag;
- :mod:`.cli`: what the two command lines share (one-line errors, exit codes).
"""
