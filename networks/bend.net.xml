<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-15T03:44:21.664815+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="bend.nod.xml"/>
        <edge-files value="bend.edg.xml"/>
    </input>

    <output>
        <output-file value="bend.net.xml"/>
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

    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,4.00,5.00" origBoundary="0.00,0.00,4.00,5.00" projParameter="!"/>

    <edge id="road" from="start" to="end" priority="-1" spreadType="center" shape="0.00,0.00 2.00,0.00 2.10,0.00 2.21,0.01 2.31,0.02 2.42,0.04 2.52,0.07 2.62,0.10 2.72,0.13 2.81,0.17 2.91,0.22 3.00,0.27 3.09,0.32 3.18,0.38 3.26,0.45 3.34,0.51 3.41,0.59 3.49,0.66 3.55,0.74 3.62,0.82 3.68,0.91 3.73,1.00 3.78,1.09 3.83,1.19 3.87,1.28 3.90,1.38 3.93,1.48 3.96,1.58 3.98,1.69 3.99,1.79 4.00,1.90 4.00,2.00 4.00,5.00">
        <lane id="road_0" index="0" speed="0.20" length="8.14" width="0.30" shape="-0.00,-0.15 2.00,-0.15 2.11,-0.15 2.22,-0.14 2.33,-0.13 2.45,-0.11 2.56,-0.07 2.66,-0.04 2.78,-0.01 2.98,0.09 3.07,0.14 3.17,0.19 3.27,0.26 3.35,0.33 3.44,0.40 3.52,0.48 3.60,0.56 3.74,0.73 3.81,0.83 3.86,0.93 3.91,1.02 3.97,1.13 4.04,1.33 4.07,1.44 4.11,1.55 4.13,1.67 4.14,1.78 4.15,1.89 4.15,2.00 4.15,5.00"/>
        <lane id="road_1" index="1" speed="0.20" length="8.14" width="0.30" shape="0.00,0.15 2.00,0.15 2.20,0.16 2.39,0.19 2.58,0.24 2.84,0.35 3.01,0.45 3.17,0.57 3.30,0.70 3.50,0.91 3.60,1.07 3.69,1.25 3.76,1.43 3.81,1.61 3.84,1.80 3.85,1.91 3.85,5.00"/>
    </edge>

    <junction id="end" type="dead_end" x="4.00" y="5.00" incLanes="road_0 road_1" intLanes="" shape="4.30,5.00 3.70,5.00"/>
    <junction id="start" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.30 -0.00,-0.30"/>

</net>
