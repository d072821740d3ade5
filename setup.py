"""robosuite-push: a simulated Franka Panda in robosuite imitates a box push seen in a video."""

from pathlib import Path

from setuptools import find_packages, setup

HERE = Path(__file__).resolve().parent

setup(
    name="robosuite_push",
    version="0.1.0",
    description="Imitation of pushing from video demonstrations, in robosuite",
    long_description=(HERE / "README.md").read_text() if (HERE / "README.md").exists() else "",
    long_description_content_type="text/markdown",
    license="MIT",
    python_requires=">=3.10",
    packages=find_packages(include=["robosuite_push", "robosuite_push.*"]),
    package_data={"robosuite_push": ["env/assets/*.xml", "env/assets/tags/*.png"]},
    install_requires=[
        "robosuite==1.5.2",
        # robosuite 1.5.2 breaks with MuJoCo 3.10+ (mj_fullM signature, MjData.qM, joint types).
        "mujoco>=3.3,<3.10",
        # Headless OpenCV. robosuite also pulls in opencv-python (same cv2 module, with GUI libs);
        # `make venv` pins both to this version and reinstalls the headless build last, so
        # `import cv2` is the headless one (see README, "Installing").
        "opencv-python-headless==4.11.0.86",
        "numpy>=1.24",
        "scipy>=1.10",
        "h5py>=3.8",
        "matplotlib>=3.7",
        "tqdm>=4.60",
        "cma>=3.3",
    ],
    extras_require={
        # robomimic judges the exported datasets in the tests. It needs torch and torchvision:
        # constraints.txt pins the releases that lie on this project's machines' disk.
        "test": ["pytest>=7", "hypothesis>=6", "gymnasium>=1.0", "robomimic==0.3.0"],
        "video": ["imageio>=2.30", "imageio-ffmpeg>=0.5"],
        "benchmark": ["pupil-apriltags>=1.0.4"],
        "ray": ["ray>=2.61,<3", "pyyaml>=6"],
    },
)
