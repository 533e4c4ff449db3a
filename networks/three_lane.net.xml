<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-15T03:44:22.088212+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="three_lane.nod.xml"/>
        <edge-files value="three_lane.edg.xml"/>
    </input>

    <output>
        <output-file value="three_lane.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <report>
        <xml-validation value="never"/>
    </report>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,10.00,0.00" origBoundary="0.00,0.00,10.00,0.00" projParameter="!"/>

    <edge id="road" from="start" to="end" priority="-1" spreadType="center">
        <lane id="road_0" index="0" speed="0.20" length="10.00" width="0.30" shape="0.00,-0.30 10.00,-0.30"/>
        <lane id="road_1" index="1" speed="0.20" length="10.00" width="0.30" shape="0.00,-0.00 10.00,-0.00"/>
        <lane id="road_2" index="2" speed="0.20" length="10.00" width="0.30" shape="0.00,0.30 10.00,0.30"/>
    </edge>

    <junction id="end" type="dead_end" x="10.00" y="0.00" incLanes="road_0 road_1 road_2" intLanes="" shape="10.00,-0.45 10.00,0.45"/>
    <junction id="start" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.45 0.00,-0.45"/>

</net>
