<?xml version="1.0" encoding="UTF-8"?>
<!-- Lanes 0.30 m wide, speed limit 0.2 m/s. spreadType="center" puts the road on the node line. -->
<edges>
    <edge id="road" from="start" to="end" numLanes="3" width="0.3" speed="0.2" spreadType="center"/>
</edges>
