<?xml version="1.0" encoding="UTF-8"?>
<!-- Stage 1 on the S-bend with cars in view: the robots of skills_s_bend.rou.xml and a SUMO car
     ahead of each, as skills_traffic.rou.xml does on the straight road, so the skills learn to keep
     and change lanes through both curves with a car close in the camera. -->
<routes>
    <vType id="robot" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.20" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="0,0.6,1">
        <param key="hero_sumo.role" value="learner"/>
    </vType>
    <vType id="pacer" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.10" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="1,0.3,0.1"/>
    <vType id="runner" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.16" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="1,0.8,0.1"/>
    <route id="straight" edges="road"/>
    <vehicle id="skill_0" type="robot" route="straight" depart="0" departLane="0" departPos="0.8"/>
    <vehicle id="skill_1" type="robot" route="straight" depart="0" departLane="1" departPos="4.5"/>
    <vehicle id="pacer_0" type="pacer" route="straight" depart="0" departLane="0" departPos="1.8" departSpeed="0.08"/>
    <vehicle id="runner_1" type="runner" route="straight" depart="0" departLane="1" departPos="5.1" departSpeed="0.1"/>
</routes>
