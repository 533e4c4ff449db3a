"""Robot sensors over the Bullet world: a 2-D lidar and a first-person camera (TinyRenderer, or the
same image rasterised with numpy: ``RasterCamera``). Both read poses in Bullet's frame."""

from hero_sumo.sim.sensors.camera import Camera, CameraConfig
from hero_sumo.sim.sensors.lidar import Lidar, LidarBoxes, LidarConfig
from hero_sumo.sim.sensors.raster import GroundView, RasterCamera, SceneParts, paint_polygons

__all__ = ["Camera", "CameraConfig", "GroundView", "Lidar", "LidarBoxes", "LidarConfig", "RasterCamera", "SceneParts", "paint_polygons"]
