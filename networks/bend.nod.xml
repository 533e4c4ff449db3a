<?xml version="1.0" encoding="UTF-8"?>
<!-- Held out of training: a two-lane road with one 90-degree left bend on a 2 m radius (tighter
     than anything trained on), 2 m straight before it and 3 m after (8.1 m). -->
<nodes>
    <node id="start" x="0.0" y="0.0"/>
    <node id="end" x="4.0000" y="5.0000"/>
</nodes>
