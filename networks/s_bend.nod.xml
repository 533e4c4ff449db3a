<?xml version="1.0" encoding="UTF-8"?>
<!-- A two-lane S-bend at the testbed's scale: 1.5 m straight, 60 degrees left and 60 degrees right
     on 3 m radii, 1.5 m straight (9.3 m along the centre line). -->
<nodes>
    <node id="start" x="0.0" y="0.0"/>
    <node id="end" x="8.1962" y="3.0000"/>
</nodes>
