<?xml version="1.0" encoding="UTF-8"?>
<!-- The paper's cooperative lane change at the testbed's scale (HERO, Sec. V).
     learner_0 starts behind the plodding blocker in lane 0 and must change to lane 1;
     learner_1 runs in lane 1 beside it and has to make room; learner_2 runs ahead in lane 1.
     Learners are marked by the vType param hero_sumo.role=learner; the env randomises their
     start positions around departPos at every reset (seeded). -->
<routes>
    <vType id="robot" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.20" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="0,0.6,1">
        <param key="hero_sumo.role" value="learner"/>
    </vType>
    <vType id="plodder" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.03" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="1,0.3,0.1">
        <param key="hero_sumo.role" value="blocker"/>
    </vType>

    <route id="straight" edges="road"/>

    <vehicle id="blocker" type="plodder" route="straight" depart="0" departLane="0" departPos="2.2" departSpeed="0.03"/>
    <vehicle id="learner_0" type="robot" route="straight" depart="0" departLane="0" departPos="1.2" departSpeed="0"/>
    <vehicle id="learner_1" type="robot" route="straight" depart="0" departLane="1" departPos="1.0" departSpeed="0"/>
    <vehicle id="learner_2" type="robot" route="straight" depart="0" departLane="1" departPos="1.9" departSpeed="0"/>
</routes>
