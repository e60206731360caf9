"""Rosbag adapters: read a bag's input topics as samples, write the monitor's outputs as a bag,
and play a bag over DDS with /clock (``skid-monitor replay``, ``skid-monitor demo``)."""
