<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-15T03:44:21.916182+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="s_bend.nod.xml"/>
        <edge-files value="s_bend.edg.xml"/>
    </input>

    <output>
        <output-file value="s_bend.net.xml"/>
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

    <location netOffset="0.00,0.00" convBoundary="0.00,0.00,8.20,3.00" origBoundary="0.00,0.00,8.20,3.00" projParameter="!"/>

    <edge id="road" from="start" to="end" priority="-1" spreadType="center" shape="0.00,0.00 1.50,0.00 1.63,0.00 1.76,0.01 1.89,0.03 2.02,0.05 2.15,0.07 2.28,0.10 2.40,0.14 2.53,0.18 2.65,0.23 2.77,0.28 2.89,0.34 3.00,0.40 3.11,0.47 3.22,0.54 3.33,0.62 3.43,0.70 3.53,0.79 3.62,0.88 3.71,0.97 3.80,1.07 3.88,1.17 3.96,1.28 4.03,1.39 4.10,1.50 4.17,1.61 4.24,1.72 4.32,1.83 4.40,1.93 4.48,2.03 4.57,2.12 4.67,2.21 4.77,2.30 4.87,2.38 4.98,2.46 5.08,2.53 5.20,2.60 5.31,2.66 5.43,2.72 5.55,2.77 5.67,2.82 5.79,2.86 5.92,2.90 6.05,2.93 6.18,2.95 6.30,2.97 6.43,2.99 6.57,3.00 6.70,3.00 8.20,3.00">
        <lane id="road_0" index="0" speed="0.20" length="9.29" width="0.30" shape="-0.00,-0.15 1.50,-0.15 1.64,-0.15 1.78,-0.14 1.91,-0.12 2.04,-0.10 2.18,-0.08 2.32,-0.04 2.45,-0.00 2.58,0.04 2.71,0.09 2.83,0.14 2.96,0.21 3.08,0.27 3.19,0.34 3.30,0.42 3.42,0.50 3.53,0.59 3.63,0.68 3.73,0.77 3.82,0.87 3.91,0.97 4.00,1.08 4.08,1.20 4.16,1.31 4.23,1.42 4.30,1.53 4.36,1.64 4.44,1.74 4.52,1.84 4.59,1.93 4.67,2.01 4.77,2.10 4.87,2.19 4.96,2.26 5.07,2.34 5.16,2.40 5.27,2.47 5.38,2.53 5.49,2.58 5.61,2.63 5.72,2.68 5.84,2.72 5.96,2.76 6.08,2.78 6.20,2.80 6.32,2.82 6.45,2.84 6.58,2.85 6.70,2.85 8.20,2.85"/>
        <lane id="road_1" index="1" speed="0.20" length="9.29" width="0.30" shape="0.00,0.15 1.50,0.15 1.62,0.15 1.74,0.16 1.87,0.18 2.00,0.20 2.12,0.22 2.24,0.24 2.35,0.28 2.48,0.32 2.59,0.37 2.71,0.42 2.82,0.47 2.92,0.53 3.03,0.60 3.14,0.66 3.24,0.74 3.33,0.81 3.43,0.90 3.51,0.99 3.60,1.07 3.69,1.17 3.76,1.26 3.84,1.36 3.90,1.47 3.97,1.58 4.04,1.69 4.12,1.80 4.20,1.92 4.28,2.02 4.37,2.13 4.47,2.23 4.57,2.32 4.67,2.41 4.78,2.50 4.89,2.58 5.00,2.66 5.13,2.73 5.24,2.79 5.37,2.86 5.49,2.91 5.62,2.96 5.74,3.00 5.88,3.04 6.02,3.08 6.16,3.10 6.28,3.12 6.41,3.14 6.56,3.15 6.70,3.15 8.20,3.15"/>
    </edge>

    <junction id="end" type="dead_end" x="8.20" y="3.00" incLanes="road_0 road_1" intLanes="" shape="8.20,2.70 8.20,3.30"/>
    <junction id="start" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,0.30 -0.00,-0.30"/>

</net>
