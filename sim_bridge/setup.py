# ament_python (colcon) still builds through setup.py and needs these data files in the install
# space; everything else is in pyproject.toml.
from setuptools import setup

setup(
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/sac_eo_sim_bridge"]),
        ("share/sac_eo_sim_bridge", ["package.xml"]),
    ],
)
