<?xml version="1.0" encoding="UTF-8"?>
<!-- Stage 1 on the three-lane road with robot-like cars ahead of AND behind each robot in the lanes
     next to it, at the speeds the options drive the robots (slow 0.04, cruise 0.10, fast 0.14 m/s):
     skills_three_lane_close.rou.xml has them only ahead and all at 0.10 m/s, and its skills' lane
     change still met a robot of lane 1 in 9 of 12 collisions on three_lane. Each robot: a peer 0.6-0.8 m ahead and one 0.6-0.7 m
     behind in every lane beside it; the peer behind is the faster one where it can close in. -->
<routes>
    <vType id="robot" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.20" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="0,0.6,1">
        <param key="hero_sumo.role" value="learner"/>
    </vType>
    <vType id="pacer" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.10" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="1,0.3,0.1"/>
    <vType id="runner" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.16" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="1,0.8,0.1"/>
    <vType id="peer" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.10" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="0,0.6,1"/>
    <vType id="peer_slow" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.04" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="0,0.6,1"/>
    <vType id="peer_fast" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.14" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="0,0.6,1"/>
    <route id="straight" edges="road"/>
    <vehicle id="skill_0" type="robot" route="straight" depart="0" departLane="0" departPos="1.0"/>
    <vehicle id="skill_1" type="robot" route="straight" depart="0" departLane="1" departPos="4.0"/>
    <vehicle id="skill_2" type="robot" route="straight" depart="0" departLane="2" departPos="7.0"/>
    <vehicle id="pacer_0" type="pacer" route="straight" depart="0" departLane="0" departPos="2.0" departSpeed="0.08"/>
    <vehicle id="runner_1" type="runner" route="straight" depart="0" departLane="1" departPos="4.6" departSpeed="0.1"/>
    <vehicle id="pacer_2" type="pacer" route="straight" depart="0" departLane="2" departPos="8.0" departSpeed="0.08"/>
    <vehicle id="peer_0b" type="peer_fast" route="straight" depart="0" departLane="1" departPos="0.4" departSpeed="0.14"/>
    <vehicle id="peer_0a" type="peer_slow" route="straight" depart="0" departLane="1" departPos="1.7" departSpeed="0.04"/>
    <vehicle id="peer_1b0" type="peer_fast" route="straight" depart="0" departLane="0" departPos="3.3" departSpeed="0.14"/>
    <vehicle id="peer_1b2" type="peer" route="straight" depart="0" departLane="2" departPos="3.4" departSpeed="0.10"/>
    <vehicle id="peer_1a2" type="peer_slow" route="straight" depart="0" departLane="2" departPos="4.6" departSpeed="0.04"/>
    <vehicle id="peer_1a0" type="peer" route="straight" depart="0" departLane="0" departPos="4.8" departSpeed="0.10"/>
    <vehicle id="peer_2b" type="peer_fast" route="straight" depart="0" departLane="1" departPos="6.3" departSpeed="0.14"/>
    <vehicle id="peer_2a" type="peer" route="straight" depart="0" departLane="1" departPos="7.6" departSpeed="0.10"/>
</routes>
